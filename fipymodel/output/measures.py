"""Where on a result's grid, and what is measured there, for the paper statements.

Walls, outlet, axis, distances to the walls, near-wall velocity against a
straight wall, changes between states, the Hagen-Poiseuille error.  Helpers
of the criteria in ``fipymodel.output.statements``; they read a result Dataset
(dims ``("y", "x")``, NaN outside the medium, a ``mask`` variable, the
scene's geometry in the attributes) or one slice of a sweep (a swept
geometry parameter is then a scalar coordinate).
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from fipymodel.exact_profiles import poiseuille_vy

__all__ = ["inside", "values", "grid", "scalar", "spacing", "wall_cells", "outlet_values",
           "centreline", "segment_distance", "wall_distances", "outer_cells_per_row",
           "row_half_width", "longest_run", "slanted_wall_ratio", "relative_change",
           "poiseuille_error", "funnel_poiseuille_ratio"]


def inside(ds: xr.Dataset) -> np.ndarray:
    """(y, x) booleans: True in the medium."""
    return np.asarray(ds["mask"].values, dtype=bool)


def values(ds: xr.Dataset, name: str) -> np.ndarray:
    """``name`` as a (y, x) array (NaN outside the medium)."""
    return np.asarray(ds[name].transpose("y", "x").values)


def grid(ds: xr.Dataset) -> tuple[np.ndarray, np.ndarray]:
    """Cell-centre coordinates ``(X, Y)``, each (y, x)."""
    return np.meshgrid(ds["x"].values, ds["y"].values)


def scalar(ds: xr.Dataset, name: str) -> float:
    """An attribute of a single run, or the same quantity as a variable or
    coordinate of a sweep slice (a swept parameter)."""
    if name in ds.attrs:
        return float(ds.attrs[name])
    if name in ds.variables:
        return float(ds[name].values)
    raise KeyError(f"the dataset has no attribute or variable {name!r} "
                   f"(attributes: {', '.join(sorted(ds.attrs)) or 'none'})")


def spacing(ds: xr.Dataset) -> float:
    """The cell size h (from the cell centres)."""
    return float(np.diff(ds["x"].values[:2])[0])


def wall_cells(ds: xr.Dataset) -> np.ndarray:
    """(y, x) booleans: medium cells with a wall face (left, right or below them
    is no medium; the bottom row's lower faces are the outlet, the top row's
    upper faces the inlet)."""
    m = inside(ds)
    pad = np.pad(m, 1, constant_values=False)
    left, right, below = ~pad[1:-1, :-2], ~pad[1:-1, 2:], ~pad[:-2, 1:-1]
    below[0, :] = False
    above = ~pad[2:, 1:-1]
    above[-1, :] = False
    return m & (left | right | below | above)


def outer_cells_per_row(ds: xr.Dataset) -> list[tuple[int, int, int]]:
    """For every row with medium: ``(row, leftmost column, rightmost column)``."""
    m = inside(ds)
    out = []
    for j in range(m.shape[0]):
        cols = np.flatnonzero(m[j])
        if cols.size:
            out.append((j, int(cols[0]), int(cols[-1])))
    return out


def outlet_values(ds: xr.Dataset, name: str) -> np.ndarray:
    """``name`` in the bottom-row medium cells (the outlet)."""
    row = np.asarray(ds[name].isel(y=0).values)
    return row[inside(ds)[0]]


def centreline(ds: xr.Dataset, name: str) -> np.ndarray:
    """``name`` on x = 0 (the mean of the two central columns), bottom to top."""
    v = values(ds, name)
    nx = v.shape[1]
    return v[:, nx // 2] if nx % 2 else 0.5 * (v[:, nx // 2 - 1] + v[:, nx // 2])


def segment_distance(px, py, a: tuple[float, float], b: tuple[float, float]) -> np.ndarray:
    """Euclidean distance of the points ``(px, py)`` from the segment ``a``-``b``."""
    (ax, ay), (bx, by) = a, b
    dx, dy = bx - ax, by - ay
    length2 = dx * dx + dy * dy
    t = 0.0 if length2 == 0 else np.clip(((px - ax) * dx + (py - ay) * dy) / length2, 0.0, 1.0)
    return np.hypot(px - (ax + t * dx), py - (ay + t * dy))


def wall_distances(ds: xr.Dataset) -> tuple[np.ndarray, np.ndarray]:
    """Distance of every cell centre from the slanted walls and from the straight walls.

    From the geometry attributes ``H``, ``L``, ``L0``, ``H1`` (the funnel shape;
    a custom ``mask`` is not read): the slanted walls join ``(+-L0, 0)`` to
    ``(+-L, H - H1)``, the straight walls are ``x = +-L`` for
    ``H - H1 <= y <= H``.  A straight channel (``L0 = L``) has no slanted
    wall: its slanted distance is ``inf`` everywhere.  Returns
    ``(slanted, straight)``, each (y, x).
    """
    H, L, L0, H1 = (scalar(ds, k) for k in ("H", "L", "L0", "H1"))
    H2 = H - H1
    X, Y = grid(ds)
    ax_ = np.abs(X)                       # both halves alike (mirror images)
    straight = segment_distance(ax_, Y, (L, H2 if L0 < L else 0.0), (L, H))
    slanted = (segment_distance(ax_, Y, (L0, 0.0), (L, H2)) if L0 < L
               else np.full(X.shape, np.inf))
    return slanted, straight


def row_half_width(ds: xr.Dataset) -> np.ndarray:
    """Half-width of the medium in every row (outermost cell centre + h/2), as a (y, 1) column."""
    X, _ = grid(ds)
    m = inside(ds)
    width = np.max(np.where(m, np.abs(X), 0.0), axis=1) + 0.5 * spacing(ds)
    return np.where(m.any(axis=1), width, np.nan)[:, None]


def longest_run(y: np.ndarray, ok: np.ndarray, name: str) -> dict:
    """The longest run of consecutive True in ``ok``: ``{name}_from_y`` and
    ``{name}_to_y`` (-1 for none)."""
    best, start, span = (-1, -1), None, -1
    for k, flag in enumerate(list(ok) + [False]):
        if flag and start is None:
            start = k
        elif not flag and start is not None:
            if k - start > span:
                best, span = (start, k - 1), k - start
            start = None
    lo, hi = best
    return {f"{name}_from_y": float(y[lo]) if lo >= 0 else -1.0,
            f"{name}_to_y": float(y[hi]) if hi >= 0 else -1.0}


def slanted_wall_ratio(ds: xr.Dataset, near_wall: float, margin: float):
    """|vy| near the slanted walls over |vy| at the same distance from the straight walls.

    Band: cells whose nearest wall is slanted, within ``near_wall`` of it.
    Reference: cells nearest a straight wall, more than ``margin`` above the
    funnel entrance and below the inlet; their median |vy| per distance,
    linear in the distance between cell centres and 0 at the wall (no slip).
    In every section the same flow passes, so equal distances compare like
    with like.  Returns ``(ratio, band)``: the ratio in the band's cells (in
    ``ds[band]`` order) and the band as (y, x) booleans; an empty band (a
    straight channel) or no reference gives an empty ratio.
    """
    H, H1 = scalar(ds, "H"), scalar(ds, "H1")
    slanted, straight = wall_distances(ds)
    (_, Y), m = grid(ds), inside(ds)
    vy = np.abs(values(ds, "vy"))
    band = m & (slanted < straight) & (slanted <= near_wall)
    ref = m & (straight <= slanted) & (straight <= near_wall + spacing(ds)) \
        & (Y > H - H1 + margin) & (Y < H - margin)
    if not band.any() or not ref.any():
        return np.zeros(0), band
    d = np.round(straight[ref], 12)
    levels = np.unique(d)
    profile = np.array([np.median(vy[ref][d == level]) for level in levels])
    return vy[band] / np.interp(slanted[band], np.r_[0.0, levels], np.r_[0.0, profile]), band


def relative_change(a: xr.Dataset, b: xr.Dataset, names=("vx", "vy", "p", "J")) -> float:
    """Largest max-norm difference of the fields relative to each field's scale in ``b``."""
    out = 0.0
    for name in names:
        if name in a and name in b:
            x, y = values(a, name), values(b, name)
            out = max(out, float(np.nanmax(np.abs(x - y)) / np.nanmax(np.abs(y))))
    return out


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
    -(q + g) L^2 / (2 eta) with q = dp/dy on the axis (docs/model.md statement 2)."""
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
