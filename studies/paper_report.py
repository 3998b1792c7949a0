"""Reproduction report: every statement of the paper (docs/model.md section 7), measured.

Reads the datasets and figures written by ``studies/reproduce_paper.py`` into
the same directory, checks each statement with the criteria of
``fipymodel.output.statements``, and writes ``REPORT.md`` (table, numbers, figures)
and ``report.json`` (the verdicts)::

    python studies/reproduce_paper.py            # n = 200 datasets and figures
    python studies/paper_report.py               # -> studies/output/paper/REPORT.md
    python studies/paper_report.py --out-dir DIR # after reproduce_paper.py --quick --out-dir DIR

Besides those datasets it solves three small companions at the same grid:
the straight channel (statement 2: Hagen-Poiseuille at y = 0.5), the
constant-viscosity funnel (with inertia) at eta0 = 1 and 0.1 (the funnel's ratio to the local
Poiseuille formula) and, if the transient ran on another grid, the steady
state on the transient's grid (statement 8).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import xarray as xr

import fipymodel as fm
from fipymodel.output import statements as st

DEFAULT_OUT = Path("studies/output/paper")


def load(out_dir: Path) -> dict:
    datasets = {}
    for name in ("steady", "constant", "lam", "transient"):
        path = out_dir / f"{name}.nc"
        if not path.is_file():
            raise SystemExit(f"{path} is missing: run python studies/reproduce_paper.py "
                             f"--out-dir {out_dir} first")
        with xr.open_dataset(path) as ds:
            datasets[name] = ds.load()
    return datasets


def companions(ds: dict) -> dict:
    """The extra runs the statements need, on the steady (or transient) grid."""
    n, nt = int(ds["steady"].attrs["n"]), int(ds["transient"].attrs["n"])
    out = {"channel": fm.solve(fm.scene("channel", n=n)),
           "funnel_eta1": fm.solve(fm.scene("funnel-newtonian", n=n, inertia=True)),
           "funnel_eta0.1": fm.solve(fm.scene("funnel-newtonian", n=n, eta0=0.1, inertia=True))}
    base = fm.scene("paper", n=nt)
    out["steady_transient_grid"] = ds["steady"] if nt == n else fm.solve(base)
    return out


def verdicts(ds: dict, extra: dict) -> list:
    steady = ds["steady"]
    v2 = st.statement_2(extra["channel"], extra["funnel_eta1"])
    ratio01 = st.funnel_poiseuille_ratio(extra["funnel_eta0.1"])
    v2.measured.update({f"{k}_eta0.1": val for k, val in ratio01.items()})
    return [st.statement_1(steady), v2, st.statement_3(steady), st.statement_4(steady),
            st.statement_5(steady), st.statement_6(steady, ds["constant"]),
            st.statement_7(ds["lam"]), st.statement_8(ds["transient"], extra["steady_transient_grid"])]


#: the numbers shown in the summary table, per statement (all are in the details)
KEY_NUMBERS = {
    1: ("asymmetry_threshold", "asymmetry_vx", "asymmetry_vy", "asymmetry_p", "asymmetry_J"),
    3: ("max_p", "y_of_max_p", "x_of_max_p_over_half_width", "max_p_with_corner",
        "y_of_max_p_with_corner", "fraction_funnel_rows_max_at_wall", "spread_y0.9_over_max_p"),
    4: ("top_fraction_above_0.95_J0", "fraction_rows_wall_J_near_Jstar",
        "wall_J_near_Jstar_from_y", "wall_J_near_Jstar_to_y", "max_wall_J", "y_of_max_wall_J",
        "median_wall_J_funnel", "outlet_centre_J"),
    5: ("max_vx_above_0.6_over_max_vx", "dead_zone_fraction_of_band", "dead_zone_area",
        "min_ratio_to_straight_wall", "y_of_min_ratio"),
    6: ("fraction_cells_lower_speed", "fraction_cells_lower_J", "max_J_ratio", "y_of_max_J_ratio",
        "fraction_cells_lower_abs_vx", "outflow_ratio"),
    8: ("vx_funnel_over_top", "late_snapshot_t", "last_snapshot_t", "late_flow_change",
        "late_J_change", "flow_change_to_steady", "J_change_to_steady"),
}


def _note_3(m: dict) -> str:
    return (f"Reading: the overall max p = {m['max_p_with_corner']:.3g} lies at y = "
            f"{m['y_of_max_p_with_corner']:.3g}, in the outlet corner rows where p is singular "
            f"(it grows with n); above y = {st.CORNER_ZONE:g} the max is {m['max_p']:.3g} at "
            f"y = {m['y_of_max_p']:.3g}, and {m['fraction_funnel_rows_max_at_wall']:.0%} of the "
            "funnel rows have their max p in their outer half.")


def _note_4(m: dict) -> str:
    return (f"Reading: the wall J is near J* in {m['fraction_rows_wall_J_near_Jstar']:.0%} of the "
            f"rows, without a break from y = {m['wall_J_near_Jstar_from_y']:.3g} to "
            f"{m['wall_J_near_Jstar_to_y']:.3g}; the largest wall J is "
            f"{m['max_wall_J']:.3g} at y = {m['y_of_max_wall_J']:.3g} (the inlet brings J0 and the "
            "wall layer is ground on its way down).")


def _note_5(m: dict) -> str:
    return (f"Reading: {m['dead_zone_fraction_of_band']:.1%} of the near-slanted-wall band "
            f"(area {m['dead_zone_area']:.3g}) moves at under {st.DEAD_RATIO:g} x the straight-"
            f"wall speed at the same distance; the slowest cell has "
            f"{m['min_ratio_to_straight_wall']:.3g} x at y = {m['y_of_min_ratio']:.3g}.")


def _note_6(m: dict) -> str:
    return (f"Reading: speed lower in {m['fraction_cells_lower_speed']:.2%} and J lower in "
            f"{m['fraction_cells_lower_J']:.2%} of the cells; the largest J ratio "
            f"variable/constant is {m['max_J_ratio']:.5g} at y = {m['y_of_max_J_ratio']:.3g}; "
            f"|vx| alone is lower in {m['fraction_cells_lower_abs_vx']:.0%} of the cells (in the "
            "upper channel vx is tiny and changes sign).")


def _note_8(m: dict) -> str:
    its = m.get("newton_iterations_between_late_snapshots")
    text = (f"Reading: from t = {m['late_snapshot_t']:g} to {m['last_snapshot_t']:g} the flow "
            f"changed by {m['late_flow_change']:.3g} and J by {m['late_J_change']:.3g}")
    if its == 0:
        text += (" (the steps in between needed no Newton iteration: the earlier state already "
                 "satisfied the equations to the tolerance, so the change is exactly 0 and the "
                 "comparison with the independent steady solve is the stronger check)")
    return text + (f"; the last snapshot differs from the steady solve by "
                   f"{m['flow_change_to_steady']:.3g} (flow) and {m['J_change_to_steady']:.3g} (J).")


#: a sentence reading each statement's numbers (keyed by statement number)
NOTES = {3: _note_3, 4: _note_4, 5: _note_5, 6: _note_6, 8: _note_8}


def _fmt(value) -> str:
    return f"{value:.5g}" if isinstance(value, float) else str(value)


def _key_numbers(v: st.Verdict) -> str:
    keys = [k for k in KEY_NUMBERS.get(v.number, ()) if k in v.measured] or list(v.measured)[:6]
    return ", ".join(f"{k} = {_fmt(v.measured[k])}" for k in keys)


def _outcome(v: st.Verdict) -> str:
    return "yes" if v.holds else "**no** (" + ", ".join(v.failed_checks()) + ")"


def markdown(ds: dict, results: list, figures: dict, calibration: dict | None, wall: float) -> str:
    a = ds["steady"].attrs
    held = sum(v.holds for v in results)
    lines = [
        "# Reproduction report: Fomicheva et al. (2021), funnel-shaped crusher", "",
        f"Generated by `python studies/paper_report.py` from the datasets of "
        f"`studies/reproduce_paper.py` (steady grid n = {int(a['n'])}, h = {float(a['h']):g}; "
        f"transient grid n = {int(ds['transient'].attrs['n'])}).  Scene `paper`: viscosity law "
        f"`{a['viscosity']}`, eta0 = {float(a['eta0']):g}, eta_star = {float(a['eta_star']):g}, "
        f"lam = {float(a['lam']):g}, alpha = {float(a['alpha']):g}, g = {float(a['g']):g}, "
        f"J0 = {float(a['J0']):g}, grinding `{a['grinding']}`.  Criteria: "
        "`fipymodel/statements.py` (thresholds and their reasons are its module constants); "
        "each check below says what it tests and where.  A statement holds when all its "
        "checks pass; a failing check is a finding, not a tolerance to loosen.", "",
        f"**{held} of {len(results)} statements hold.**", "",
        "| # | the paper says | the criterion | measured | holds |", "|---|---|---|---|---|"]
    for v in results:
        cells = (v.statement, v.criterion, _key_numbers(v), _outcome(v))
        lines.append(f"| {v.number} | " + " | ".join(c.replace("|", "\\|") for c in cells)
                     + " |")
    lines += ["", "## Details: what each check tests, and what it measured", ""]
    for v in results:
        lines += [f"### Statement {v.number}: {v.statement}", "", f"Criterion: {v.criterion}.", ""]
        lines += [f"* **{name}**: {'pass' if ok else '**FAIL**'} - tests: "
                  f"{v.tests.get(name, 'see fipymodel/statements.py')}"
                  for name, ok in v.checks.items()]
        lines += ["", "Measured: " + "; ".join(f"{k} = {_fmt(val)}"
                                              for k, val in v.measured.items()), ""]
        note = NOTES.get(v.number)
        if note is not None:
            lines += [note(v.measured), ""]
    m2 = results[1].measured
    lines += ["## Hagen-Poiseuille check (paper: relative error below 1 % at y = 0.5)", "",
              f"Straight channel, constant viscosity, n = {int(a['n'])}: relative L2 error of vy at "
              f"y = 0.5 is {100 * m2['poiseuille_error_y0.5']:.3f} %.  In the funnel the narrowing "
              f"disturbs the flow far upstream: the centreline vy over the local formula "
              f"-(q + g) L^2 / (2 eta0) is {m2['ratio_y0.5']:.3f} at y = 0.5 and "
              f"{m2['ratio_y0.8']:.3f} at y = 0.8 for eta0 = 1, {m2['ratio_y0.5_eta0.1']:.3f} and "
              f"{m2['ratio_y0.8_eta0.1']:.3f} for eta0 = 0.1 (an independent solver: 0.88 and 0.77 "
              "at y = 0.5, within 1.5 % at y = 0.8).", ""]
    if calibration:
        lines += ["## Calibration of eta0 and eta_star", "",
                  f"`studies/calibrate_viscosity.py` (n = {calibration['n']}, {calibration['cases']} "
                  f"cases) chose law `{calibration['law']}`, eta0 = {calibration['eta0']:g}, "
                  f"eta_star = {calibration['eta_star']:g}: statements "
                  f"{calibration['statements_held']} hold there; failing: "
                  f"{calibration['failing'] or 'none'} (scored with the criteria of the calibration run; "
                  "rerun it after a change of `fipymodel/statements.py`).  Table: "
                  "`studies/output/calibration/calibration.md`.", ""]
    lines += ["## Figures", ""]
    for number in sorted(figures, key=int):
        fig = figures[number]
        lines += [f"**Fig. {number}.** {fig['caption']}", "", f"![Fig. {number}]({Path(fig['file']).name})", ""]
    lines += [f"Report generated in {wall:.0f} s (companion runs included)."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="write the paper reproduction report")
    ap.add_argument("--out-dir", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--calibration", type=Path,
                    default=Path("studies/output/calibration/calibration.json"))
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    ds = load(args.out_dir)
    results = verdicts(ds, companions(ds))
    figures_file = args.out_dir / "figures.json"
    figures = json.loads(figures_file.read_text()) if figures_file.is_file() else {}
    calibration = json.loads(args.calibration.read_text()) if args.calibration.is_file() else None
    text = markdown(ds, results, figures, calibration, time.perf_counter() - t0)
    (args.out_dir / "REPORT.md").write_text(text)
    payload = [{"number": v.number, "statement": v.statement, "criterion": v.criterion,
                "holds": v.holds, "checks": v.checks, "tests": v.tests, "measured": v.measured}
               for v in results]
    (args.out_dir / "report.json").write_text(json.dumps(payload, indent=1, default=float))
    print("RESULT " + " ".join(f"statement_{v.number}={int(v.holds)}" for v in results))
    print(f"written {args.out_dir / 'REPORT.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
