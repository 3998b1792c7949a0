"""The paper's qualitative statements (docs/model.md section 7) as numeric criteria on Datasets.

Each ``statement_N(...)`` takes result Datasets (from :func:`fipymodel.solve`
or :func:`fipymodel.sweep`) and returns a :class:`Verdict`: the statement,
its checks (name -> passed), what each check tests (``tests``: threshold and
where it is evaluated), the measured numbers and whether all checks hold.
Every criterion can fail on a plausible wrong solution (tests/test_statements.py
feeds one to each).  The thresholds are module constants with their reasons.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import xarray as xr

from fipymodel.output.measures import (centreline, funnel_poiseuille_ratio, grid, inside, longest_run,
                       outer_cells_per_row, outlet_values, poiseuille_error, relative_change,
                       row_half_width, scalar, slanted_wall_ratio, spacing, values, wall_cells)

__all__ = ["Verdict", "STATEMENTS", "statement_1", "statement_2", "statement_3", "statement_4",
           "statement_5", "statement_6", "statement_7", "statement_8", "wall_cells",
           "outlet_values", "centreline", "symmetry_threshold", "relative_change",
           "poiseuille_error", "funnel_poiseuille_ratio"]

STATEMENTS = {
    1: "all fields symmetric about x = 0 (vx antisymmetric; vy, p, J symmetric)",
    2: "straight channel: vy within 1 % of Hagen-Poiseuille at y = 0.5",
    3: "p constant across high sections, rising toward the funnel, highest near the "
       "slanted walls, dropping to 0 at the outlet",
    4: "J = J0 over most of the top; J near J* = 1 near the walls at all heights and in "
       "the narrowing; intermediate J at the outlet centre",
    5: "vx significant only in and near the funnel; dead zones (vy ~ 0) at the slanted walls",
    6: "variable viscosity: lower velocities and lower J everywhere than constant eta0",
    7: "larger lam lowers J at the outlet; at lam = 0.2 J is close to J* over almost "
       "the whole outlet",
    8: "start-up: vx appears first in the funnel; the fields approach the steady state "
       "(relative change between late snapshots < 1e-4)",
}

#: statement 1: the residual tolerance bounds the iteration error only up to a
#: condition factor.  The calibration's slowest converging cases (n = 50, final
#: residuals about 5e-9 at tolerance 1e-8) are asymmetric by up to 1.3e-7 = 13
#: tolerances; 100 tolerances leaves a margin of about 8.  Round-off floor: a
#: direct solve at n = 200 is symmetric to 2e-14.
SYMMETRY_FACTOR, ROUNDOFF_ASYMMETRY = 100.0, 1e-12
#: statement 3: p is singular at the outlet corners (x = +-L0, y = 0), its
#: maximum there grows with n (0.72, 0.77, 0.94 at n = 30, 50, 200); rows with
#: centres above y = 0.05 (a quarter of the outlet half-width) are judged.
CORNER_ZONE = 0.05
#: statement 4: J* = 1; "near J*" is within 5 % of the range J0 - J* above J*.
J_STAR, NEAR_J_STAR = 1.0, 0.05
#: statement 5: cells within NEAR_WALL of a slanted wall are compared with the
#: straight walls' |vy| at the same distance (same flow rate through every
#: section); "dead" is below DEAD_RATIO of it, and a dead zone covers at least
#: DEAD_FRACTION of that band (a zone, not a stray cell: 3 cells at n = 50).
NEAR_WALL, DEAD_RATIO, DEAD_FRACTION = 0.1, 0.5, 0.01
#: statement 5: straight-wall reference cells lie this far from the funnel
#: entrance and from the inlet.
REFERENCE_MARGIN = 0.1
#: statement 8: relative max-norm change below which a state counts as steady;
#: "late" snapshots lie in the second half of the run and are at least one
#: transit time H / max|vy| apart (so that a near-zero change is not just a short interval).
STEADY_CHANGE, LATE_FRACTION = 1e-4, 0.5


@dataclass
class Verdict:
    """Outcome of one statement: what was measured, what each check tests, and whether it holds."""

    number: int
    criterion: str
    measured: dict = field(default_factory=dict)
    checks: dict = field(default_factory=dict)
    tests: dict = field(default_factory=dict)

    @property
    def holds(self) -> bool:
        return all(self.checks.values())

    @property
    def statement(self) -> str:
        return STATEMENTS[self.number]

    def failed_checks(self) -> list:
        return [name for name, ok in self.checks.items() if not ok]

    def check(self, name: str, passed, tests: str) -> None:
        """Record one check: its outcome and what it tests."""
        self.checks[name] = bool(passed)
        self.tests[name] = tests


# -- 1, 2: symmetry and Hagen-Poiseuille -------------------------------------------

def symmetry_threshold(ds: xr.Dataset) -> float:
    """Largest relative mirror asymmetry a converged solve may show: 100 x its
    ``tolerance``, at least 1e-12."""
    return max(SYMMETRY_FACTOR * scalar(ds, "tolerance"), ROUNDOFF_ASYMMETRY)


def statement_1(steady: xr.Dataset) -> Verdict:
    """Mirror asymmetry max|f - s f(-x)| / max|f| of vx (s = -1), vy, p, J within
    :func:`symmetry_threshold` (derived from the result's solver tolerance)."""
    limit = symmetry_threshold(steady)
    v = Verdict(1, f"relative mirror asymmetry <= {limit:.3g} (100 x the solver tolerance)")
    v.measured["asymmetry_threshold"] = limit
    for name, sign in (("vx", -1), ("vy", 1), ("p", 1), ("J", 1)):
        if name not in steady:
            continue
        f = values(steady, name)
        asym = float(np.nanmax(np.abs(f - sign * f[:, ::-1])) / np.nanmax(np.abs(f)))
        v.measured[f"asymmetry_{name}"] = asym
        op = "+" if sign < 0 else "-"
        v.check(f"{name} symmetric", asym <= limit,
                f"max|{name}(x) {op} {name}(-x)| / max|{name}| over all cells <= {limit:.3g}")
    return v


def statement_2(channel: xr.Dataset, funnel: xr.Dataset | None = None) -> Verdict:
    """Relative L2 error of vy at y = 0.5 in the straight channel below 1 %;
    the funnel's centreline ratio to the local formula is reported, not judged."""
    err = poiseuille_error(channel)
    v = Verdict(2, "relative L2 error of vy at y = 0.5 below 0.01", {"poiseuille_error_y0.5": err})
    if funnel is not None:
        v.measured.update(funnel_poiseuille_ratio(funnel))
    v.check("within 1 %", err < 0.01, "straight constant-viscosity channel: relative L2 error "
            "of vy against -(q + g)(L^2 - x^2)/(2 eta) on the row nearest y = 0.5 < 0.01")
    return v


# -- 3, 4: pressure and microinertia -----------------------------------------------

def statement_3(steady: xr.Dataset) -> Verdict:
    """Pressure: flat high up, rising on the axis, highest at the slanted walls
    away from the outlet-corner singularity, near 0 at the outlet (see ``tests``)."""
    H, H1 = scalar(steady, "H"), scalar(steady, "H1")
    p, (X, Y), m = values(steady, "p"), grid(steady), inside(steady)
    width = row_half_width(steady)
    ys = steady["y"].values
    away = m & (Y > CORNER_ZONE * (1 + 1e-9))
    k_all = np.unravel_index(np.nanargmax(np.where(m, p, -np.inf)), p.shape)
    k = np.unravel_index(np.nanargmax(np.where(away, p, -np.inf)), p.shape)
    pmax = float(p[k])
    funnel_rows = [j for j in range(len(ys)) if CORNER_ZONE * (1 + 1e-9) < ys[j] < H - H1
                   and m[j].any()]
    at_wall = [abs(X[j, np.nanargmax(np.where(m[j], p[j], -np.inf))]) > 0.5 * width[j, 0]
               for j in funnel_rows]
    high = int(np.argmin(np.abs(ys - 0.9)))
    c = centreline(steady, "p")
    upper = (ys > 0.35) & (ys < 0.95)
    axis_H1 = float(c[int(np.argmin(np.abs(ys - H1)))])
    v = Verdict(3, f"p flat at y = 0.9, rising down the axis, its maximum over rows above "
                   f"y = {CORNER_ZONE:g} (the outlet-corner singularity excluded; the overall one "
                   "is reported) in the funnel at the wall, in every funnel row too; ~0 at the "
                   "outlet")
    v.measured = {
        "max_p": pmax, "y_of_max_p": float(Y[k]),
        "x_of_max_p_over_half_width": float(abs(X[k]) / width[k[0], 0]),
        "max_p_with_corner": float(p[k_all]), "y_of_max_p_with_corner": float(Y[k_all]),
        "corner_max_over_max_p": float(p[k_all]) / pmax,
        "fraction_funnel_rows_max_at_wall": float(np.mean(at_wall)) if at_wall else 0.0,
        "spread_y0.9_over_max_p": float(np.nanmax(p[high]) - np.nanmin(p[high])) / pmax,
        "max_p_over_centreline_at_H1": pmax / axis_H1 if axis_H1 > 0 else float("inf"),
        "outlet_mean_p_over_max_p": float(np.mean(outlet_values(steady, "p"))) / pmax}
    mm = v.measured
    v.check("constant across y = 0.9", mm["spread_y0.9_over_max_p"] < 0.02,
            "(max - min) of p on the row nearest y = 0.9 < 2 % of max p")
    v.check("rises downward on the axis", np.all(np.diff(c[upper]) < 0),
            "centreline p strictly increasing downward from y = 0.95 to y = 0.35")
    v.check("max in the funnel", mm["y_of_max_p"] < H - H1,
            f"max p over y > {CORNER_ZONE:g} lies below the funnel entrance y = H - H1")
    v.check("max near a slanted wall", mm["x_of_max_p_over_half_width"] > 0.5,
            f"max p over y > {CORNER_ZONE:g} lies in the outer half of its row")
    v.check("highest at the wall in every funnel row", at_wall and all(at_wall),
            f"in every row with {CORNER_ZONE:g} < y < H - H1 the row's max p lies in its "
            "outer half")
    v.check("funnel max > 2x the axis at H1", mm["max_p_over_centreline_at_H1"] > 2,
            f"max p over y > {CORNER_ZONE:g} above twice the centreline p at y = H1 (sharp rise)")
    v.check("near 0 at the outlet", mm["outlet_mean_p_over_max_p"] < 0.2,
            "mean p over the outlet row < 20 % of max p")
    return v


def statement_4(steady: xr.Dataset) -> Verdict:
    """Microinertia: J0 on top, J* near the walls in every row, J* at the
    funnel walls, intermediate at the outlet centre (see ``tests``)."""
    J0, H2 = scalar(steady, "J0"), scalar(steady, "H") - scalar(steady, "H1")
    near = J_STAR + NEAR_J_STAR * (J0 - J_STAR)
    J, (_, Y), m, walls = values(steady, "J"), grid(steady), inside(steady), wall_cells(steady)
    ys = steady["y"].values
    rows = [j for j, _, _ in outer_cells_per_row(steady)]
    wall_J = np.array([np.max(J[j][walls[j]]) for j in rows])
    ok = wall_J <= near
    top = J[-1][m[-1]]
    v = Verdict(4, f"J0 on the top row; near J* (J <= {near:.3g} = J* + {NEAR_J_STAR:g} "
                   "(J0 - J*)) at the wall cells of every row; J* at the funnel walls; "
                   "intermediate J at the outlet centre")
    v.measured = {
        "top_fraction_above_0.95_J0": float(np.mean(top > 0.95 * J0)),
        "fraction_rows_wall_J_near_Jstar": float(np.mean(ok)),
        **longest_run(ys[rows], ok, "wall_J_near_Jstar"),
        "max_wall_J": float(wall_J.max()), "y_of_max_wall_J": float(ys[rows][np.argmax(wall_J)]),
        "median_wall_J_funnel": float(np.median(J[walls & (Y < H2)])),
        "outlet_centre_J": float(centreline(steady, "J")[0])}
    mm = v.measured
    v.check("J0 over the top", mm["top_fraction_above_0.95_J0"] >= 0.9,
            "J > 0.95 J0 in at least 90 % of the top row")
    v.check("J* at the walls at all heights", ok.all(),
            f"in every row the largest J of its wall cells <= {near:.3g} "
            "(reported: the longest run of rows where it holds, from/to y; -1: none)")
    v.check("J* at the funnel walls", mm["median_wall_J_funnel"] < 1.1,
            "median J of the wall cells below the funnel entrance (y < H - H1) < 1.1")
    v.check("intermediate at the outlet centre", 1.05 < mm["outlet_centre_J"] < J0 - 1,
            "J on the axis in the outlet row between 1.05 and J0 - 1")
    return v


# -- 5, 6: velocities ----------------------------------------------------------------

def statement_5(steady: xr.Dataset) -> Verdict:
    """vx confined to the funnel; a dead zone at the slanted walls, judged
    against the straight walls at the same distance (``measures.slanted_wall_ratio``)."""
    vx, (_, Y) = values(steady, "vx"), grid(steady)
    ratio, band = slanted_wall_ratio(steady, NEAR_WALL, REFERENCE_MARGIN)
    dead = ratio < DEAD_RATIO
    k = int(np.argmin(ratio)) if ratio.size else None
    v = Verdict(5, f"vx confined below y = 0.6; near-wall |vy| (within {NEAR_WALL:g} of a "
                   "slanted wall) against |vy| at the same distance from the straight walls")
    v.measured = {"max_vx_above_0.6_over_max_vx": float(np.nanmax(np.abs(vx[Y > 0.6]))
                                                       / np.nanmax(np.abs(vx))),
                  "slanted_wall_band_cells": int(band.sum()),
                  "dead_zone_fraction_of_band": float(np.mean(dead)) if ratio.size else 0.0,
                  "dead_zone_area": float(dead.sum() * spacing(steady) ** 2),
                  "min_ratio_to_straight_wall": float(ratio[k]) if k is not None else float("nan"),
                  "y_of_min_ratio": float(Y[band][k]) if k is not None else float("nan")}
    v.check("vx only near the funnel", v.measured["max_vx_above_0.6_over_max_vx"] < 0.2,
            "max |vx| above y = 0.6 < 20 % of max |vx|")
    v.check("dead zones at the slanted walls",
            v.measured["dead_zone_fraction_of_band"] >= DEAD_FRACTION,
            f"|vy| below {DEAD_RATIO:g} x the straight walls' |vy| at the same distance in at "
            f"least {DEAD_FRACTION:.0%} of the cells within {NEAR_WALL:g} of a slanted wall "
            "(a straight channel has no such cells and fails)")
    return v


def statement_6(steady: xr.Dataset, constant: xr.Dataset) -> Verdict:
    """Against eta = eta0 everywhere: lower speed |v| and lower J in every cell
    of the common mask (strictly: a run equal to its reference fails)."""
    common = inside(steady) & inside(constant)
    _, Y = grid(steady)
    speed_v = np.hypot(values(steady, "vx"), values(steady, "vy"))[common]
    speed_c = np.hypot(values(constant, "vx"), values(constant, "vy"))[common]
    Jv, Jc = values(steady, "J")[common], values(constant, "J")[common]
    v = Verdict(6, f"speed |v| and J strictly lower than with eta = eta0, cell by cell on the "
                   f"{int(common.sum())} cells of the common mask")
    v.measured = {
        "fraction_cells_lower_speed": float(np.mean(speed_v < speed_c)),
        "fraction_cells_lower_J": float(np.mean(Jv < Jc)),
        "fraction_cells_lower_abs_vy": float(np.mean(np.abs(values(steady, "vy")[common])
                                                     < np.abs(values(constant, "vy")[common]))),
        "fraction_cells_lower_abs_vx": float(np.mean(np.abs(values(steady, "vx")[common])
                                                     < np.abs(values(constant, "vx")[common]))),
        "max_speed_ratio": float(np.max(speed_v / speed_c)), "max_J_ratio": float(np.max(Jv / Jc)),
        "y_of_max_J_ratio": float(Y[common][np.argmax(Jv / Jc)]),
        "y_of_max_speed_ratio": float(Y[common][np.argmax(speed_v / speed_c)]),
        "outflow_ratio": scalar(steady, "outflow_rate") / scalar(constant, "outflow_rate")}
    mm = v.measured
    v.check("lower speed everywhere", mm["fraction_cells_lower_speed"] == 1.0,
            "|v| = hypot(vx, vy) strictly lower than with eta = eta0 in every common cell "
            "(|vx| alone is reported, not judged: it changes sign)")
    v.check("lower J everywhere", mm["fraction_cells_lower_J"] == 1.0,
            "J strictly lower than with eta = eta0 in every common cell")
    return v


# -- 7, 8: lam and the start-up ------------------------------------------------------

def statement_7(lam_sweep: xr.Dataset) -> Verdict:
    """Outlet mean J strictly decreasing with lam; at the largest lam (0.2) at
    least 80 % of the outlet cells have J < 1.25 ("close to J*": within 1.3 %
    of the range J0 - J* = 19)."""
    lams = [float(val) for val in lam_sweep["lam"].values]
    means = [float(np.mean(outlet_values(lam_sweep.sel(lam=val), "J"))) for val in lams]
    last = outlet_values(lam_sweep.sel(lam=max(lams)), "J")
    v = Verdict(7, "2 checks on the outlet row's J across the lam values")
    v.measured = {**{f"outlet_mean_J_lam{val:g}": mean for val, mean in zip(lams, means)},
                  f"outlet_fraction_J_below_1.25_lam{max(lams):g}": float(np.mean(last < 1.25))}
    order = np.argsort(lams)
    v.check("larger lam, lower outlet J", np.all(np.diff(np.array(means)[order]) < 0),
            "mean J over the outlet row strictly decreasing with lam")
    v.check("J* over the outlet at the largest lam", float(np.mean(last < 1.25)) >= 0.8,
            "J < 1.25 in at least 80 % of the outlet cells at the largest lam")
    return v


def statement_8(transient: xr.Dataset, steady: xr.Dataset) -> Verdict:
    """vx first in the funnel; the two last snapshots (late, a transit time
    apart) differ by less than 1e-4 and the last one is within 1e-4 of the
    steady solution, flow (v, p) and J judged apart; every step converged."""
    times = transient["time"].values
    early = transient.isel(time=0)
    vx = np.abs(early["vx"])
    funnel, top = float(vx.where(early.y < 0.3).max()), float(vx.where(early.y > 0.6).max())
    late, prev = transient.isel(time=-1), transient.isel(time=max(len(times) - 2, 0))
    t_late, t_prev = float(times[-1]), float(times[max(len(times) - 2, 0)])
    transit = scalar(steady, "H") / max(float(np.nanmax(np.abs(late["vy"].values))), 1e-300)
    record = next((name for name in ("snapshot_reason", "reason")   # format 2, format 1
                   if name in transient.variables), None)
    reasons = ([str(r) for r in transient[record].values] if record is not None
               else [str(transient.attrs.get("reason", "unknown"))])
    v = Verdict(8, f"vx first in the funnel; late snapshots t = {t_prev:g} and {t_late:g} "
                   f"unchanged and at the steady state (relative max-norm change < "
                   f"{STEADY_CHANGE:.0e}); every step converged")
    v.measured = {"first_snapshot_t": float(times[0]),
                  "vx_funnel_over_top": funnel / max(top, 1e-300), "late_snapshot_t": t_prev,
                  "last_snapshot_t": t_late, "transit_time": transit,
                  "late_flow_change": relative_change(late, prev, ("vx", "vy", "p")),
                  "late_J_change": relative_change(late, prev, ("J",)),
                  "flow_change_to_steady": relative_change(late, steady, ("vx", "vy", "p")),
                  "J_change_to_steady": relative_change(late, steady, ("J",)),
                  "snapshots_converged": float(sum(r == "converged" for r in reasons))}
    if "newton_iterations" in transient.variables:
        its = transient["newton_iterations"].values
        v.measured["newton_iterations_between_late_snapshots"] = float(its[-1] - its[-2]) \
            if len(its) > 1 else 0.0
    mm = v.measured
    v.check("vx first in the funnel", funnel > 5 * top,
            "first snapshot: max |vx| below y = 0.3 > 5x max |vx| above y = 0.6")
    v.check("two late snapshots", len(times) > 1 and t_prev >= LATE_FRACTION * t_late
            and t_late - t_prev >= transit,
            f"the last two snapshots lie in the second half of the run and at least one transit "
            f"time H / max|vy| ({transit:.3g}) apart")
    v.check("late flow unchanged", mm["late_flow_change"] < STEADY_CHANGE,
            f"vx, vy, p: max|f(t_last) - f(t_late)| / max|f(t_late)| < {STEADY_CHANGE:.0e}")
    v.check("late J unchanged", mm["late_J_change"] < STEADY_CHANGE,
            f"J: the same between the two late snapshots < {STEADY_CHANGE:.0e}")
    v.check("every step converged", all(r == "converged" for r in reasons),
            "the per-snapshot reason is 'converged' at every snapshot")
    v.check("late flow at the steady state", mm["flow_change_to_steady"] < STEADY_CHANGE,
            f"vx, vy, p of the last snapshot within {STEADY_CHANGE:.0e} (relative, max norm) "
            "of the steady solve on the same grid")
    v.check("late J at the steady state", mm["J_change_to_steady"] < STEADY_CHANGE,
            f"J of the last snapshot within {STEADY_CHANGE:.0e} of the steady solve "
            "(J relaxes last, in the no-slip wall layer)")
    return v
