# %% [markdown]
# # Calibrating eta0 and eta_star (not given by the paper)
#
# The paper's viscosity law (eq. 2.8) has two free constants, the minimum
# viscosity eta0 (coarse grains, J = J0) and the maximum eta_star (ground,
# J = J* = 1).  We sweep candidate pairs a decade either side of the
# third-party choice (eta0, eta_star) = (0.01, 0.1), for two readings of lam:
#
# * `exponential` (eq. 2.8 as printed): eta = eta0 + (eta* - eta0) exp(-lam (J - 1));
# * `exponential-width`: eta = eta0 + (eta* - eta0) exp(-(J - 1) / lam), the reading
#   under which the paper's "lam = 0" is constant eta0 and a larger lam grinds more.
#
# Every pair is scored against the paper's statements 1, 3-7 (docs/model.md
# section 7) with the numeric criteria of `fipymodel.output.statements`:
# statements 1, 3, 4, 5 at lam = 0.125, statement 6 against eta = eta0,
# statement 7 over lam = 0.05, 0.125, 0.2.
#
#     python studies/calibrate_viscosity.py [--n 50] [--workers 2] [--out-dir studies/output/calibration]
#
# Writes `calibration.nc` (every case), `calibration.md` (the score table and
# the choice) and `calibration.png` (checks passed per pair and law).

# %%
from __future__ import annotations

import argparse
import itertools
import json
import pathlib
import time

import numpy as np
import xarray as xr

import fipymodel as fm
from fipymodel.output import statements as st

ETA0 = [0.001, 0.003, 0.01, 0.03, 0.1]
ETA_STAR = [0.01, 0.03, 0.1, 0.3, 1.0]
LAWS = ["exponential", "exponential-width"]
LAMS = [0.05, 0.125, 0.2]
JUDGED = (1, 3, 4, 5, 6, 7)


QUICK = {"n": 20, "eta0": [0.01, 0.1], "eta_star": [0.1, 0.3]}   # --quick: 3 pairs, n = 20


def candidate_pairs():
    """Every (eta0, eta_star) of the grid with eta_star > eta0."""
    return [(a, b) for a, b in itertools.product(ETA0, ETA_STAR) if b > a]


def run_cases(n: int, workers: int, out_dir: pathlib.Path):
    """The sweep (law x lam x pair) and the constant-eta0 runs (one per eta0)."""
    pairs = candidate_pairs()
    base = fm.scene("paper", n=n)
    cases = fm.sweep(base, viscosity=LAWS, lam=LAMS,
                     zipped={"eta0": [a for a, _ in pairs], "eta_star": [b for _, b in pairs]},
                     zip_dim="pair", workers=workers, store=out_dir / "cases")
    constant = fm.sweep(base.replace(viscosity="constant"), eta0=ETA0, workers=workers,
                        store=out_dir / "cases")
    return cases, constant


def score(cases: xr.Dataset, constant: xr.Dataset) -> list[dict]:
    """One row per (law, pair): the verdict of every judged statement."""
    rows = []
    for law, k in itertools.product(cases["viscosity"].values, cases["pair"].values):
        case = cases.sel(viscosity=law, pair=k)
        eta0, eta_star = float(case["eta0"]), float(case["eta_star"])
        row = {"law": str(law), "eta0": eta0, "eta_star": eta_star, "verdicts": {}}
        if not np.all(case["converged"].values == 1):
            row["error"] = "; ".join(sorted({str(e)[:80] for e in case["error"].values if e}))
            rows.append(row)
            continue
        mid = case.sel(lam=0.125)
        verdicts = [st.statement_1(mid), st.statement_3(mid), st.statement_4(mid),
                    st.statement_5(mid), st.statement_6(mid, constant.sel(eta0=eta0)),
                    st.statement_7(case)]
        row["verdicts"] = {v.number: v for v in verdicts}
        rows.append(row)
    return rows


def choose(rows: list[dict], law: str) -> dict:
    """Among ``law``'s pairs: most statements held, then most checks passed,
    then nearest (in log) to the third-party pair (0.01, 0.1)."""
    rows = [r for r in rows if r["law"] == law and r["verdicts"]]

    def key(row):
        v = row["verdicts"].values()
        held = sum(x.holds for x in v)
        checks = sum(sum(x.checks.values()) for x in v)
        distance = abs(np.log10(row["eta0"] / 0.01)) + abs(np.log10(row["eta_star"] / 0.1))
        return (-held, -checks, distance)
    return min(rows, key=key)


def table(rows: list[dict]) -> str:
    head = "| law | eta0 | eta_star | " + " | ".join(f"S{i}" for i in JUDGED) + \
           " | held | outlet J (lam 0.05 / 0.125 / 0.2) | failing checks |"
    lines = [head, "|" + "---|" * (len(JUDGED) + 6)]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['law']} | {r['eta0']:g} | {r['eta_star']:g} | "
                         + " | ".join("-" for _ in JUDGED) + f" | - | - | did not converge: {r['error']} |")
            continue
        v = r["verdicts"]
        m7 = v[7].measured
        outlet = " / ".join(f"{m7[f'outlet_mean_J_lam{lam:g}']:.2f}" for lam in LAMS)
        failing = "; ".join(f"S{i}: {', '.join(v[i].failed_checks())}" for i in JUDGED if not v[i].holds)
        lines.append(f"| {r['law']} | {r['eta0']:g} | {r['eta_star']:g} | "
                     + " | ".join("yes" if v[i].holds else "**no**" for i in JUDGED)
                     + f" | {sum(x.holds for x in v.values())}/{len(JUDGED)} | {outlet} | {failing} |")
    return "\n".join(lines)


def figure(rows: list[dict], path: pathlib.Path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(LAWS), figsize=(5.2 * len(LAWS), 4.2), constrained_layout=True)
    total = sum(len(v.checks) for v in next(r for r in rows if r["verdicts"])["verdicts"].values())
    for ax, law in zip(np.atleast_1d(axes), LAWS):
        grid = np.full((len(ETA_STAR), len(ETA0)), np.nan)
        for r in rows:
            if r["law"] == law and r["verdicts"]:
                grid[ETA_STAR.index(r["eta_star"]), ETA0.index(r["eta0"])] = \
                    sum(sum(v.checks.values()) for v in r["verdicts"].values())
        im = ax.imshow(grid, origin="lower", vmin=0, vmax=total, cmap="viridis")
        for (i, j), value in np.ndenumerate(grid):
            if np.isfinite(value):
                ax.text(j, i, f"{int(value)}", ha="center", va="center", color="w")
        ax.set_xticks(range(len(ETA0)), [f"{v:g}" for v in ETA0])
        ax.set_yticks(range(len(ETA_STAR)), [f"{v:g}" for v in ETA_STAR])
        ax.set_xlabel("eta0")
        ax.set_ylabel("eta_star")
        ax.set_title(f"{law}: checks passed (of {total})")
    fig.colorbar(im, ax=axes, shrink=0.8)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description="calibrate eta0 and eta_star against the paper")
    ap.add_argument("--n", type=int, default=50)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out-dir", type=pathlib.Path, default=pathlib.Path("studies/output/calibration"))
    ap.add_argument("--quick", action="store_true",
                    help=f"n = {QUICK['n']}, eta0 in {QUICK['eta0']}, eta_star in {QUICK['eta_star']}")
    ap.add_argument("--rescore", action="store_true",
                    help="score the saved calibration.nc and constant.nc again, without solving")
    args = ap.parse_args(argv)
    if args.quick:
        global ETA0, ETA_STAR
        ETA0, ETA_STAR, args.n = QUICK["eta0"], QUICK["eta_star"], QUICK["n"]
    args.out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if args.rescore:
        cases = xr.load_dataset(args.out_dir / "calibration.nc")
        constant = xr.load_dataset(args.out_dir / "constant.nc")
    else:
        cases, constant = run_cases(args.n, args.workers, args.out_dir)
        cases.to_netcdf(args.out_dir / "calibration.nc")
        constant.to_netcdf(args.out_dir / "constant.nc")
    rows = score(cases, constant)
    figure(rows, args.out_dir / "calibration.png")
    # the defaults come from the law docs/model.md specifies (eq. 2.8 as printed);
    # the other reading of lam is reported beside it
    best = {law: choose(rows, law) for law in LAWS}
    summary = {"n": int(cases.attrs["n"]), "cases": int(cases.attrs["cases"]),
               "failed_cases": int(cases.attrs["failed_cases"]),
               "solve_wall_time_s": float(cases.attrs["study_wall_time_s"])}
    for law, row in best.items():
        held = [i for i in JUDGED if row["verdicts"][i].holds]
        summary[law] = {"eta0": row["eta0"], "eta_star": row["eta_star"], "statements_held": held,
                        "failing": {i: row["verdicts"][i].failed_checks() for i in JUDGED
                                    if i not in held}}
    summary.update({"law": LAWS[0], **{k: summary[LAWS[0]][k] for k in ("eta0", "eta_star",
                                                                        "statements_held", "failing")}})
    (args.out_dir / "calibration.json").write_text(json.dumps(summary, indent=1))
    text = [f"# Calibration of eta0 and eta_star (n = {summary['n']})", "",
            "Generated by `python studies/calibrate_viscosity.py`; criteria in "
            f"`fipymodel/statements.py`.  {summary['cases']} cases, {summary['failed_cases']} did "
            "not converge (cold-start Newton, see the table).", "", table(rows), ""]
    for law, info in ((law, summary[law]) for law in LAWS):
        text.append(f"* best `{law}`: eta0 = {info['eta0']:g}, eta_star = {info['eta_star']:g}; "
                    f"statements held {info['statements_held']}; failing: {info['failing'] or 'none'}.")
    text += ["", "![checks passed](calibration.png)"]
    (args.out_dir / "calibration.md").write_text("\n".join(text) + "\n")
    for law in LAWS:
        info = summary[law]
        print(f"RESULT law={law} eta0={info['eta0']:g} eta_star={info['eta_star']:g} "
              f"held={len(info['statements_held'])}/{len(JUDGED)}")
    print(f"RESULT cases={summary['cases']} failed={summary['failed_cases']} "
          f"wall={time.perf_counter() - t0:.0f}s")


# %%
if __name__ == "__main__":
    main()
