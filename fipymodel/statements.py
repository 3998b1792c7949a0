"""The paper's qualitative statements (MODEL.md section 7) as numeric criteria on Datasets.

Each ``statement_N(...)`` takes result Datasets (from :func:`fipymodel.solve`
or :func:`fipymodel.sweep`) and returns a :class:`Verdict`: the statement,
the criterion with its thresholds, the measured numbers and whether it holds.
The thresholds and their reasons are in each function's docstring; the
calibration study, the reproduction report and the tests all use these.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import xarray as xr

from .exact import poiseuille_vy

__all__ = ["Verdict", "STATEMENTS", "statement_1", "statement_2", "statement_3", "statement_4",
           "statement_5", "statement_6", "statement_7", "statement_8", "wall_cells",
           "outlet_values", "centreline"]

STATEMENTS = {
    1: "all fields symmetric about x = 0 (vx antisymmetric; vy, p, J symmetric)",
    2: "straight channel: vy within 1 % of Hagen-Poiseuille at y = 0.5",
    3: "p constant across high sections, rising toward the funnel, highest near the "
       "slanted walls, dropping to 0 at the outlet",
    4: "J = J0 over most of the top; J near J* = 1 at the walls and in the narrowing; "
       "intermediate J at the outlet centre",
    5: "vx significant only in and near the funnel; dead zones (vy ~ 0) at the slanted walls",
    6: "variable viscosity: lower velocities and lower J everywhere than constant eta0",
    7: "larger lam lowers J at the outlet; at lam = 0.2 J is close to J* over almost "
       "the whole outlet",
    8: "start-up: vx appears first in the funnel; the late state is steady "
       "(relative change < 1e-4)",
}


@dataclass
class Verdict:
    """Outcome of one statement: what was measured and whether the criterion holds."""

    number: int
    criterion: str
    measured: dict = field(default_factory=dict)
    checks: dict = field(default_factory=dict)

    @property
    def holds(self) -> bool:
        return all(self.checks.values())

    @property
    def statement(self) -> str:
        return STATEMENTS[self.number]

    def failed_checks(self) -> list:
        return [name for name, ok in self.checks.items() if not ok]


# -- where on the grid -----------------------------------------------------------

def _inside(ds) -> np.ndarray:
    return np.asarray(ds["mask"].values, dtype=bool)


def wall_cells(ds) -> np.ndarray:
    """(y, x) booleans: medium cells with a wall face (left, right or below them
    is no medium; the bottom row's lower faces are the outlet, the top row's
    upper faces the inlet)."""
    m = _inside(ds)
    pad = np.pad(m, 1, constant_values=False)
    left, right, below = ~pad[1:-1, :-2], ~pad[1:-1, 2:], ~pad[:-2, 1:-1]
    below[0, :] = False
    above = ~pad[2:, 1:-1]
    above[-1, :] = False
    return m & (left | right | below | above)


def outlet_values(ds, name: str) -> np.ndarray:
    """``name`` in the bottom-row medium cells (the outlet)."""
    row = np.asarray(ds[name].isel(y=0).values)
    return row[_inside(ds)[0]]


def centreline(ds, name: str) -> np.ndarray:
    """``name`` on x = 0 (the mean of the two central columns), bottom to top."""
    v = np.asarray(ds[name].transpose("y", "x").values)
    nx = v.shape[1]
    return v[:, nx // 2] if nx % 2 else 0.5 * (v[:, nx // 2 - 1] + v[:, nx // 2])


def _grid(ds):
    X, Y = np.meshgrid(ds["x"].values, ds["y"].values)
    return X, Y


def _scalar(ds, name) -> float:
    """An attribute of a single run, or the same statistic as a variable of a sweep slice."""
    return float(ds.attrs[name]) if name in ds.attrs else float(ds[name].values)


def _values(ds, name):
    return np.asarray(ds[name].transpose("y", "x").values)


# -- the statements --------------------------------------------------------------

def statement_1(steady: xr.Dataset) -> Verdict:
    """Mirror asymmetry max|f - s f(-x)| / max|f| below 1e-8 for vx (s = -1), vy, p, J."""
    measured, checks = {}, {}
    for name, sign in (("vx", -1), ("vy", 1), ("p", 1), ("J", 1)):
        if name not in steady:
            continue
        f = _values(steady, name)
        measured[f"asymmetry_{name}"] = float(np.nanmax(np.abs(f - sign * f[:, ::-1]))
                                              / np.nanmax(np.abs(f)))
        checks[f"{name} symmetric"] = measured[f"asymmetry_{name}"] <= 1e-8
    return Verdict(1, "relative mirror asymmetry <= 1e-8", measured, checks)


def poiseuille_error(channel: xr.Dataset, y: float = 0.5) -> float:
    """Relative L2 error of vy at height ``y`` of a straight constant-viscosity channel."""
    a = channel.attrs
    row = channel.sel(y=y, method="nearest")
    keep = np.isfinite(row["vy"].values)
    x = row["x"].values[keep]
    exact = poiseuille_vy(x, p0=a["p0"], g=a["g"], eta=a["eta0"], L=a["L"], H=a["H"])
    return float(np.linalg.norm(row["vy"].values[keep] - exact) / np.linalg.norm(exact))


def funnel_poiseuille_ratio(funnel: xr.Dataset, heights=(0.5, 0.8)) -> dict:
    """Centreline vy of a constant-viscosity funnel over the local Poiseuille value
    -(q + g) L^2 / (2 eta) with q = dp/dy on the axis (MODEL.md statement 2)."""
    a = funnel.attrs
    y = funnel["y"].values
    vy, p = centreline(funnel, "vy"), centreline(funnel, "p")
    q = np.gradient(p, y)
    out = {}
    for h in heights:
        k = int(np.argmin(np.abs(y - h)))
        formula = -(q[k] + a["g"]) * a["L"] ** 2 / (2 * a["eta0"])
        out[f"ratio_y{h}"] = float(vy[k] / formula)
    return out


def statement_2(channel: xr.Dataset, funnel: xr.Dataset | None = None) -> Verdict:
    """Relative L2 error of vy at y = 0.5 in the straight channel below 1 %;
    the funnel's centreline ratio to the local formula is reported, not judged."""
    err = poiseuille_error(channel)
    measured = {"poiseuille_error_y0.5": err}
    if funnel is not None:
        measured.update(funnel_poiseuille_ratio(funnel))
    return Verdict(2, "relative L2 error of vy at y = 0.5 below 0.01", measured,
                   {"within 1 %": err < 0.01})


def statement_3(steady: xr.Dataset) -> Verdict:
    """Spread of p across y = 0.9 under 2 % of max p; centreline p increasing
    downward from y = 0.95 to y = 0.35; max p below the funnel entrance
    (y < H - H1), in the outer half of its row, and above 2x the centreline
    value at y = H1; outlet-row mean under 20 % of max p."""
    a = steady.attrs
    p, (X, Y) = _values(steady, "p"), _grid(steady)
    inside = _inside(steady)
    pmax = float(np.nanmax(p))
    ys = steady["y"].values
    high = int(np.argmin(np.abs(ys - 0.9)))
    spread = float(np.nanmax(p[high]) - np.nanmin(p[high]))
    c = centreline(steady, "p")
    upper = (ys > 0.35) & (ys < 0.95)
    k = np.unravel_index(np.nanargmax(np.where(inside, p, -np.inf)), p.shape)
    row_half_width = np.abs(X[k[0]][inside[k[0]]]).max() + 0.5 * float(a["h"])
    entrance = float(c[int(np.argmin(np.abs(ys - a["H1"])))])
    outlet_mean = float(np.mean(outlet_values(steady, "p")))
    measured = {"max_p": pmax, "spread_y0.9_over_max_p": spread / pmax,
                "y_of_max_p": float(Y[k]), "x_of_max_p_over_half_width": float(abs(X[k]) / row_half_width),
                "max_p_over_centreline_at_H1": pmax / entrance if entrance > 0 else np.inf,
                "outlet_mean_p_over_max_p": outlet_mean / pmax}
    checks = {"constant across y = 0.9": spread < 0.02 * pmax,
              "rises downward on the axis": bool(np.all(np.diff(c[upper]) < 0)),
              "max in the funnel": measured["y_of_max_p"] < a["H"] - a["H1"],
              "max near a slanted wall": measured["x_of_max_p_over_half_width"] > 0.5,
              "funnel max > 2x entrance": measured["max_p_over_centreline_at_H1"] > 2,
              "near 0 at the outlet": measured["outlet_mean_p_over_max_p"] < 0.2}
    return Verdict(3, "see statement_3 docstring: 6 checks", measured, checks)


def statement_4(steady: xr.Dataset) -> Verdict:
    """J > 0.95 J0 over >= 90 % of the top row; median wall-cell J below 1.1 in
    the funnel (y < 0.3) and below 1.5 for 0.3 < y < 0.6; outlet centre J in
    (1.05, J0 - 1)."""
    J0 = steady.attrs["J0"]
    J, (_, Y) = _values(steady, "J"), _grid(steady)
    inside, walls = _inside(steady), wall_cells(steady)
    top = J[-1][inside[-1]]
    measured = {"top_fraction_above_0.95_J0": float(np.mean(top > 0.95 * J0)),
                "median_wall_J_funnel": float(np.median(J[walls & (Y < 0.3)])),
                "median_wall_J_0.3_0.6": float(np.median(J[walls & (Y > 0.3) & (Y < 0.6)])),
                "outlet_centre_J": float(centreline(steady, "J")[0])}
    checks = {"J0 over the top": measured["top_fraction_above_0.95_J0"] >= 0.9,
              "J* at the funnel walls": measured["median_wall_J_funnel"] < 1.1,
              "near J* at the channel walls": measured["median_wall_J_0.3_0.6"] < 1.5,
              "intermediate at the outlet centre": 1.05 < measured["outlet_centre_J"] < J0 - 1}
    return Verdict(4, "see statement_4 docstring: 4 checks", measured, checks)


def statement_5(steady: xr.Dataset) -> Verdict:
    """max |vx| above y = 0.6 under 20 % of max |vx|; median |vy| of the funnel's
    wall cells (y < 0.3) under 10 % of max |vy|."""
    vx, vy, (_, Y) = _values(steady, "vx"), _values(steady, "vy"), _grid(steady)
    walls = wall_cells(steady)
    measured = {"max_vx_above_0.6_over_max_vx": float(np.nanmax(np.abs(vx[Y > 0.6]))
                                                      / np.nanmax(np.abs(vx))),
                "median_wall_vy_funnel_over_max_vy": float(np.median(np.abs(vy[walls & (Y < 0.3)]))
                                                           / np.nanmax(np.abs(vy)))}
    checks = {"vx only near the funnel": measured["max_vx_above_0.6_over_max_vx"] < 0.2,
              "dead zones at the slanted walls": measured["median_wall_vy_funnel_over_max_vy"] < 0.1}
    return Verdict(5, "see statement_5 docstring: 2 checks", measured, checks)


def statement_6(steady: xr.Dataset, constant: xr.Dataset) -> Verdict:
    """Against eta = eta0 everywhere: lower outflow, lower centreline |vy| at
    every height, lower J in every outlet cell, lower mean J."""
    cv, cc = np.abs(centreline(steady, "vy")), np.abs(centreline(constant, "vy"))
    Jv, Jc = outlet_values(steady, "J"), outlet_values(constant, "J")
    measured = {"outflow_ratio": _scalar(steady, "outflow_rate") / _scalar(constant, "outflow_rate"),
                "max_centreline_vy_ratio": float(np.max(cv / cc)),
                "max_outlet_J_ratio": float(np.max(Jv / Jc)),
                "mean_J_ratio": float(np.nanmean(_values(steady, "J"))
                                      / np.nanmean(_values(constant, "J")))}
    checks = {"lower outflow": measured["outflow_ratio"] < 1,
              "lower |vy| on the axis": measured["max_centreline_vy_ratio"] < 1,
              "lower J at the outlet": measured["max_outlet_J_ratio"] < 1,
              "lower mean J": measured["mean_J_ratio"] < 1}
    return Verdict(6, "see statement_6 docstring: 4 checks", measured, checks)


def statement_7(lam_sweep: xr.Dataset) -> Verdict:
    """Outlet mean J strictly decreasing with lam; at the largest lam (0.2) at
    least 80 % of the outlet cells have J < 1.25 ("close to J*": within 1.3 %
    of the range J0 - J* = 19)."""
    lams = [float(v) for v in lam_sweep["lam"].values]
    means = [float(np.mean(outlet_values(lam_sweep.sel(lam=v), "J"))) for v in lams]
    last = outlet_values(lam_sweep.sel(lam=max(lams)), "J")
    measured = {**{f"outlet_mean_J_lam{v:g}": m for v, m in zip(lams, means)},
                f"outlet_fraction_J_below_1.25_lam{max(lams):g}": float(np.mean(last < 1.25))}
    order = np.argsort(lams)
    checks = {"larger lam, lower outlet J": bool(np.all(np.diff(np.array(means)[order]) < 0)),
              "J* over the outlet at the largest lam": float(np.mean(last < 1.25)) >= 0.8}
    return Verdict(7, "see statement_7 docstring: 2 checks", measured, checks)


def relative_change(a: xr.Dataset, b: xr.Dataset, names=("vx", "vy", "p", "J")) -> float:
    """Largest max-norm difference of the fields relative to each field's scale."""
    out = 0.0
    for name in names:
        if name in a and name in b:
            x, y = _values(a, name), _values(b, name)
            out = max(out, float(np.nanmax(np.abs(x - y)) / np.nanmax(np.abs(y))))
    return out


def statement_8(transient: xr.Dataset, steady: xr.Dataset) -> Verdict:
    """At the first snapshot max |vx| below y = 0.3 is above 5x its maximum
    above y = 0.6; the last snapshot differs from the steady solution of the
    same grid by less than 1e-4 (relative, max norm), judged separately for
    the flow (v, p) and for J (J relaxes last, in the no-slip wall layer)."""
    early = transient.isel(time=0)
    vx = np.abs(early["vx"])
    funnel, top = float(vx.where(early.y < 0.3).max()), float(vx.where(early.y > 0.6).max())
    late = transient.isel(time=-1)
    flow = relative_change(late, steady, names=("vx", "vy", "p"))
    J = relative_change(late, steady, names=("J",))
    measured = {"first_snapshot_t": float(early["time"]), "vx_funnel_over_top": funnel / max(top, 1e-300),
                "last_snapshot_t": float(late["time"]), "flow_change_to_steady": flow,
                "J_change_to_steady": J}
    checks = {"vx first in the funnel": funnel > 5 * top, "late flow steady": flow < 1e-4,
              "late J steady": J < 1e-4}
    return Verdict(8, "see statement_8 docstring: 3 checks", measured, checks)
