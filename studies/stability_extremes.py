"""Stability on stiff and extreme scenes: every case converges or stops with a clear diagnosis.

    python studies/stability_extremes.py            # n = 50, writes studies/output/stability.md
    python studies/stability_extremes.py --quick    # n = 20 where the geometry allows

For each case the table records: converged?, the solver's reason,
iterations (steps for transients), wall time, min/max J, the fraction of
cells with J outside [1, J0], mass balance error, cells with p < 0, the
solver's events (Newton steps damped, block-GMRES fallbacks to a Picard J
step, trial steps rejected as non-finite, cells of J projected onto its
bounds) and the message of the error that stopped it.  A converged case must
also pass the checks (no NaN, mass balance to 1e-6, 1 <= J <= J0 with
compression-only grinding; 0 <= J <= J0 for a transient from the empty
crusher, which starts at J = 0; no J projected in a steady solve's last
step); a case that fails a check is marked FAILED-CHECK.
"""

from __future__ import annotations

import argparse
import math
import pathlib
import time

import numpy as np

import fipymodel as fm

OUT = pathlib.Path(__file__).parent / "output"


def angle_geometry(deg: float, L0: float) -> dict:
    g = fm.Funnel.from_angle(deg, L0=L0)
    return {"L0": g.L0, "H1": g.H1}


def cases(n: int) -> list[tuple[str, dict]]:
    """(label, scene changes); 'scene' picks the built-in scene (default paper)."""
    steady = [
        ("paper (reference)", {}),
        ("stiff sink alpha=1e3", {"alpha": 1e3}),
        ("stiff sink alpha=1e5", {"alpha": 1e5}),
        ("contrast eta*/eta0=1e3, lam=1", {"eta_star": 10.0, "lam": 1.0}),
        ("contrast eta*/eta0=1e3, lam=2", {"eta_star": 10.0, "lam": 2.0}),
        ("contrast eta*/eta0=1e6, lam=1", {"eta_star": 1e4, "lam": 1.0}),
        ("contrast eta*/eta0=1e6, lam=2", {"eta_star": 1e4, "lam": 2.0}),
        ("low viscosity eta0=1e-3", {"eta0": 1e-3}),
        ("J0=1e3", {"J0": 1e3}),
        ("strong push p0=10", {"p0": 10.0}),
        ("no driving force g=0, p0=0", {"g": 0.0, "p0": 0.0}),
        ("narrow outlet L0=0.05", {"L0": 0.05, "n": max(n, 40)}),
        ("wall angle 10 deg", {**angle_geometry(10.0, 0.2), "n": max(n, 40)}),
        ("wall angle 80 deg", angle_geometry(80.0, 0.4)),
        ("coarsest grid n=10", {"n": 10}),
        ("literal production law", {"grinding": "literal"}),
    ]
    transient = [
        ("transient alpha=1e3 dt=0.001", {"alpha": 1e3, "transient": True, "dt": 0.001,
                                          "adaptive_dt": False, "t_end": 0.01}),
        ("transient alpha=1e5 dt=0.001", {"alpha": 1e5, "transient": True, "dt": 0.001,
                                          "adaptive_dt": False, "t_end": 0.01}),
        ("transient alpha=1e3 dt=1", {"alpha": 1e3, "transient": True, "dt": 1.0,
                                      "adaptive_dt": False, "t_end": 3.0}),
        ("transient alpha=1e5 dt=1", {"alpha": 1e5, "transient": True, "dt": 1.0,
                                      "adaptive_dt": False, "t_end": 3.0}),
        ("transient dt=1 from empty crusher", {"transient": True, "dt": 1.0,
                                               "adaptive_dt": False, "t_end": 5.0}),
    ]
    bad = [
        ("bad input: eta0=nan", {"eta0": math.nan}),
        ("bad input: g=inf", {"g": math.inf}),
        ("bad input: eta0=-1", {"eta0": -1.0}),
        ("bad input: eta_star < eta0", {"eta0": 0.1, "eta_star": 0.01}),
    ]
    return steady + transient + bad


def run_case(label: str, changes: dict, n: int) -> dict:
    row = {"case": label, "converged": "no", "reason": "", "iterations": "", "time_s": "",
           "J_range": "", "J_outside": "", "mass_error": "", "p_negative": "", "events": "",
           "message": ""}
    t0 = time.perf_counter()
    try:
        sc = fm.scene("paper", **{"n": n, **changes})
        ds = fm.solve(sc)
    except (fm.ParameterError, fm.GeometryError) as exc:
        row.update(converged="rejected", message=str(exc))
        return row
    except fm.SolverDivergedError as exc:
        row.update(converged="stopped", reason=exc.reason,
                   time_s=f"{time.perf_counter() - t0:.2f}", message=str(exc)[:300])
        return row
    a = ds.attrs
    last = ds.isel(time=-1) if "time" in ds.dims else ds
    fields_ok = all(np.all(np.isfinite(last[v].values[last["mask"].values == 1]))
                    for v in ("vx", "vy", "p", "J"))
    J0 = a["J0"]
    low = 0.0 if (a["transient"] and a["initial"] == "empty") else 1.0   # the empty crusher starts at J = 0
    bounded = a["grinding"] != "compression-only" or (a["min_J"] >= low - 1e-9 and a["max_J"] <= J0 + 1e-9)
    balance_ok = a["mass_balance_error"] < 1e-6 or a["inflow_rate"] == 0
    unprojected = a.get("projected_cells_last_iteration", 0) == 0
    ok = fields_ok and bounded and balance_ok and unprojected and bool(a["converged"])
    row.update(converged="yes" if ok else "FAILED-CHECK", reason=a["reason"],
               iterations=str(a.get("steps", a["iterations"])),
               time_s=f"{time.perf_counter() - t0:.2f}",
               J_range=f"[{a['min_J']:.4g}, {a['max_J']:.4g}]",
               J_outside=f"{100 * a['fraction_J_outside']:.1f} %",
               mass_error=f"{a['mass_balance_error']:.1e}",
               p_negative=f"{100 * a['fraction_p_negative']:.1f} %",
               events=", ".join(f"{EVENTS[k]} {a[k]}" for k in EVENTS if a.get(k)),
               message="" if ok else (f"finite={fields_ok} bounded={bounded} "
                                      f"balance={balance_ok} unprojected={unprojected}"))
    return row


#: solver counters shown in the events column (when non-zero)
EVENTS = {"damped_steps": "damped", "gmres_fallbacks": "GMRES fallbacks",
          "nonfinite_trial_steps": "non-finite trials", "projected_cells_total": "projected",
          "continuation_steps": "pseudo-transient steps"}


def table(rows: list[dict]) -> str:
    cols = ["case", "converged", "reason", "iterations", "time_s", "J_range", "J_outside",
            "mass_error", "p_negative", "events", "message"]
    out = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        out.append("| " + " | ".join(str(r[c]).replace("|", "/") for c in cols) + " |")
    return "\n".join(out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="n = 20 instead of 50")
    ap.add_argument("--out", default=str(OUT / "stability.md"))
    args = ap.parse_args(argv)
    n = 20 if args.quick else 50
    rows = []
    for label, changes in cases(n):
        row = run_case(label, changes, n)
        rows.append(row)
        print(f"{label:<40} {row['converged']:<13} {row['iterations']:>5} {row['time_s']:>7}  "
              f"{row['message'][:90]}", flush=True)
    text = (f"# Stability on stiff and extreme cases (paper scene, n = {n})\n\n"
            f"Generated by `python studies/stability_extremes.py{' --quick' if args.quick else ''}`.\n\n"
            + table(rows) + "\n")
    path = pathlib.Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    print(f"written {path}")
    return rows


if __name__ == "__main__":
    main()
