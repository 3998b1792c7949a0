"""Stability on stiff and extreme scenes: every case converges or stops with a clear diagnosis.

    python studies/stability_extremes.py            # n = 50, writes studies/output/stability.md
    python studies/stability_extremes.py --quick    # n = 20 where the geometry allows
    python studies/stability_extremes.py --cases micropolar --merge
                        # only the cases whose label contains "micropolar"; their rows
                        # replace (or join) those of the existing table, the others stay

For each case the table records: converged?, the solver's reason,
iterations (steps for transients), wall time, min/max J, the fraction of
cells with J outside [1, J0], mass balance error, cells with p < 0, the
solver's events (Newton steps damped, block-GMRES fallbacks to a Picard J
step, trial steps rejected as non-finite, cells of J projected onto its
bounds) and the message of the error that stopped it.  The micropolar cases
run on ``paper-micropolar`` (eta0 = 0.01): vortex viscosity kappa / eta0 =
1e3 at micropolar length sqrt(gamma / kappa) = 0.03, a thin spin layer
(gamma tiny: N L = 200 with eta = eta0, L = 0.5), and short transients with
spin inertia s = 0 and s = 1 (from the empty crusher, and s = 1 filled).  The
thermal cases: ``paper-thermal`` convection dominated (Pe = 1e4) and with a
strong thinning (beta = 10 at Ec = 0.1, where beta T ~ 1), and
``channel-thermal`` with beta = 1 at 0.95 and 1.1 times the fold Lambda_c =
5.6478 of u'' = -Lambda xi^2 exp(u) (docs/model.md section 10): below it the lower
branch, above it the solve must stop with ``no-steady-state``.  A case may
name the stop it expects (``expect``): it is then ``stopped (expected)`` when
it stops with that reason and FAILED-CHECK when it converges or stops
otherwise.  A converged case must also pass the checks (no NaN in vx, vy, p, J, omega and T,
mass balance to 1e-6, 1 <= J <= J0 with compression-only grinding; 0 <= J <=
J0 for a transient from the empty crusher, which starts at J = 0; no J
projected in a steady solve's last step; a thermal solve not on an upper branch);
a case that fails a check is marked FAILED-CHECK.
"""

from __future__ import annotations

import argparse
import math
import pathlib
import time

import numpy as np

import fipymodel as fm
from fipymodel.solvers.thermal_fold import NO_STEADY_STATE, channel_lambda

OUT = pathlib.Path(__file__).parent / "output"


def angle_geometry(deg: float, L0: float) -> dict:
    g = fm.Funnel.from_angle(deg, L0=L0)
    return {"L0": g.L0, "H1": g.H1}


#: paper-micropolar's micropolar length sqrt(gamma / kappa) and eta0
MICROPOLAR_LENGTH, MICROPOLAR_ETA0 = 0.03, 0.01


def gamma_for_NL(NL: float, *, kappa: float, eta: float = MICROPOLAR_ETA0, L: float = 0.5) -> float:
    """gamma giving N L = ``NL``, N^2 = kappa (2 eta + kappa) / (gamma (eta + kappa))."""
    return kappa * (2 * eta + kappa) * L ** 2 / (NL ** 2 * (eta + kappa))


def micropolar_cases() -> list[tuple[str, dict]]:
    """Stiff spin coupling, a thin spin layer and spin inertia on paper-micropolar."""
    mp = {"scene": "paper-micropolar"}
    short = {"transient": True, "dt": 0.01, "adaptive_dt": False, "t_end": 0.05}
    return [
        ("micropolar kappa/eta0=1e3", {**mp, "kappa": 1e3 * MICROPOLAR_ETA0,
                                       "gamma": 1e3 * MICROPOLAR_ETA0 * MICROPOLAR_LENGTH ** 2}),
        ("micropolar gamma tiny (N L=200)", {**mp, "gamma": gamma_for_NL(200.0, kappa=0.01)}),
        ("micropolar transient s=0 dt=0.01", {**mp, **short, "s": 0.0}),
        ("micropolar transient s=1 dt=0.01", {**mp, **short, "s": 1.0}),
        # from the empty crusher s J <= 0.4 by t = 0.05; filled, s J = 20 and omega
        # relaxes on s J / (2 kappa) = 1000 time units: inertia dominates
        ("micropolar transient s=1 dt=0.01 filled", {**mp, **short, "s": 1.0,
                                                    "initial": "filled"}),
    ]


#: the fold of u'' = -Lambda xi^2 exp(u), u(+-1) = 0 (tests/test_energy.py, by shooting)
LAMBDA_C = 5.6478


def channel_Ec(fraction: float, **changes) -> float:
    """Ec of channel-thermal at Lambda = ``fraction`` Lambda_c, Lambda = beta Pe Ec S^2 L^4 / eta0
    (linear in Ec)."""
    return fraction * LAMBDA_C / channel_lambda(fm.scene("channel-thermal", **changes))(1.0)


def thermal_cases() -> list[tuple[str, dict]]:
    """Convection-dominated heating, strong thinning and the thermal-runaway fold."""
    paper, channel = {"scene": "paper-thermal"}, {"scene": "channel-thermal", "beta": 1.0}
    return [
        ("thermal Pe=1e4 (convection dominated)", {**paper, "Pe": 1e4}),
        # beta max T = 1.2 at n = 50: eta thins by exp(-beta T) = 0.3 where it is hottest
        ("thermal beta=10, Ec=0.1", {**paper, "beta": 10.0, "Ec": 0.1}),
        ("thermal channel 0.95 Lambda_c", {**channel, "Ec": channel_Ec(0.95, beta=1.0)}),
        ("thermal channel 1.1 Lambda_c (above the fold)",
         {**channel, "Ec": channel_Ec(1.1, beta=1.0), "expect": NO_STEADY_STATE}),
    ]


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
    return steady + transient + micropolar_cases() + thermal_cases() + bad


def run_case(label: str, changes: dict, n: int) -> dict:
    row = {"case": label, "converged": "no", "reason": "", "iterations": "", "time_s": "",
           "J_range": "", "J_outside": "", "mass_error": "", "p_negative": "", "events": "",
           "message": ""}
    changes = dict(changes)
    name = changes.pop("scene", "paper")
    expect = changes.pop("expect", None)
    t0 = time.perf_counter()
    try:
        sc = fm.scene(name, **{"n": n, **changes})
        ds = fm.solve(sc)
    except (fm.ParameterError, fm.GeometryError) as exc:
        row.update(converged="rejected", message=str(exc))
        return row
    except fm.SolverDivergedError as exc:
        verdict = ("stopped" if expect is None else "stopped (expected)" if exc.reason == expect
                   else "FAILED-CHECK")
        row.update(converged=verdict, reason=exc.reason,
                   time_s=f"{time.perf_counter() - t0:.2f}", message=str(exc)[:500])
        return row
    a = ds.attrs
    last = ds.isel(time=-1) if "time" in ds.dims else ds
    fields_ok = all(np.all(np.isfinite(last[v].values[last["mask"].values == 1]))
                    for v in ("vx", "vy", "p", "J", "omega", "T") if v in last)
    J0 = a["J0"]
    low = 0.0 if (a["transient"] and a["initial"] == "empty") else 1.0   # the empty crusher starts at J = 0
    bounded = a["grinding"] != "compression-only" or (a["min_J"] >= low - 1e-9 and a["max_J"] <= J0 + 1e-9)
    balance_ok = a["mass_balance_error"] < 1e-6 or a["inflow_rate"] == 0
    unprojected = a.get("projected_cells_last_iteration", 0) == 0
    lower = not str(a.get("steady_branch", "")).startswith("upper")
    ok = (fields_ok and bounded and balance_ok and unprojected and lower and bool(a["converged"])
          and expect is None)
    has_J = "min_J" in a                             # no J without grinding (channel-thermal)
    row.update(converged="yes" if ok else "FAILED-CHECK", reason=a["reason"],
               iterations=str(a.get("steps", a["iterations"])),
               time_s=f"{time.perf_counter() - t0:.2f}",
               J_range=f"[{a['min_J']:.4g}, {a['max_J']:.4g}]" if has_J else "",
               J_outside=f"{100 * a['fraction_J_outside']:.1f} %" if has_J else "",
               mass_error=f"{a['mass_balance_error']:.1e}",
               p_negative=f"{100 * a['fraction_p_negative']:.1f} %",
               events=", ".join(f"{EVENTS[k]} {a[k]}" for k in EVENTS if a.get(k)),
               message="" if ok else (f"finite={fields_ok} bounded={bounded} "
                                      f"balance={balance_ok} unprojected={unprojected} "
                                      f"lower_branch={lower}"
                                      + (f"; expected to stop with {expect}" if expect else "")))
    if "max_T" in a:
        row["message"] = (f"max T {a['max_T']:.4g}, outlet mean T {a['outlet_mean_T']:.4g}, "
                          f"branch: {a.get('steady_branch', 'only (beta = 0)')}"
                          + (f"; {row['message']}" if row["message"] else ""))
    return row


#: solver counters shown in the events column (when non-zero)
EVENTS = {"damped_steps": "damped", "gmres_fallbacks": "GMRES fallbacks",
          "nonfinite_trial_steps": "non-finite trials", "projected_cells_total": "projected",
          "continuation_steps": "pseudo-transient steps",
          "heating_continuation_steps": "Ec continuation steps"}


def table(rows: list[dict]) -> str:
    cols = ["case", "converged", "reason", "iterations", "time_s", "J_range", "J_outside",
            "mass_error", "p_negative", "events", "message"]
    out = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        out.append("| " + " | ".join(str(r[c]).replace("|", "/") for c in cols) + " |")
    return "\n".join(out)


def read_rows(text: str) -> list[dict]:
    """The rows of a table written by ``table`` (the inverse of it)."""
    lines = [ln for ln in text.splitlines() if ln.startswith("| ")]
    cols = [c.strip() for c in lines[0].strip("|").split("|")]
    return [dict(zip(cols, (c.strip() for c in ln[2:-2].split(" | ")))) for ln in lines[1:]]


def merge_rows(old: list[dict], new: list[dict]) -> list[dict]:
    """``old`` with the rows of ``new`` replacing those of the same case; new cases
    go in ``cases()`` order (before the bad-input rows)."""
    by_case = {r["case"]: r for r in old} | {r["case"]: r for r in new}
    order = [label for label, _ in cases(50)]
    known = [c for c in order if c in by_case]
    return [by_case[c] for c in known] + [r for c, r in by_case.items() if c not in order]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="n = 20 instead of 50")
    ap.add_argument("--out", default=str(OUT / "stability.md"))
    ap.add_argument("--cases", default="", help="run only the cases whose label contains this")
    ap.add_argument("--merge", action="store_true",
                    help="merge the rows into the existing table at --out (same n)")
    args = ap.parse_args(argv)
    n = 20 if args.quick else 50
    rows = []
    for label, changes in cases(n):
        if args.cases not in label:
            continue
        row = run_case(label, changes, n)
        rows.append(row)
        print(f"{label:<40} {row['converged']:<13} {row['iterations']:>5} {row['time_s']:>7}  "
              f"{row['message'][:90]}", flush=True)
    title = (f"# Stability on stiff and extreme cases (paper scene; micropolar cases on "
             f"paper-micropolar; thermal on paper-thermal and channel-thermal; n = {n})\n\n")
    path = pathlib.Path(args.out)
    note = ""
    if args.merge and path.is_file():
        old = path.read_text()
        if f"n = {n})" not in old.splitlines()[0]:
            raise SystemExit(f"{path} is not a table at n = {n}: merge only the same grid")
        rows = merge_rows(read_rows(old), rows)
        note = f" Rows of `--cases {args.cases!r}` rerun and merged (`--merge`)."
    text = (title + f"Generated by `python studies/stability_extremes.py"
            f"{' --quick' if args.quick else ''}`.{note}\n\n" + table(rows) + "\n")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    print(f"written {path}")
    return rows


if __name__ == "__main__":
    main()
