"""Grid sequencing: start a fine steady solve from the coarse solution.

Newton converges in a few iterations from a good first guess; the coarse
grid (n/2, a quarter of the cells) costs a fraction of one fine iteration.
Fields move between masked grids by bilinear interpolation on the full
rectangles (cells outside the coarse medium take their nearest medium
neighbour first; beyond the outermost cell centres the edge cells' values are
extrapolated linearly).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from fipymodel.balances.base import State
from fipymodel.geometry.shapes import GeometryError
from fipymodel.geometry.gridcheck import full_grid_size, is_good_n

__all__ = ["bilinear", "interpolate_state", "coarse_levels"]


def bilinear(x: np.ndarray, y: np.ndarray, values: np.ndarray, px: np.ndarray,
             py: np.ndarray) -> np.ndarray:
    """``values`` (shape (len(y), len(x)), on the increasing nodes ``x``, ``y``) at the
    points (px, py): f = sum of the four nodes' values with weights (1 - s)(1 - t),
    s (1 - t), (1 - s) t, s t, where s, t are the point's fractions of its interval;
    a point beyond the nodes takes the edge interval (s or t outside [0, 1]: linear
    extrapolation)."""
    i = np.clip(np.searchsorted(x, px, side="right") - 1, 0, len(x) - 2)
    j = np.clip(np.searchsorted(y, py, side="right") - 1, 0, len(y) - 2)
    s = (px - x[i]) / (x[i + 1] - x[i])
    t = (py - y[j]) / (y[j + 1] - y[j])
    return ((1 - s) * (1 - t) * values[j, i] + s * (1 - t) * values[j, i + 1]
            + (1 - s) * t * values[j + 1, i] + s * t * values[j + 1, i + 1])


def _nearest_fill(full, outside):
    if not outside.any():
        return full
    _, (jj, ii) = ndimage.distance_transform_edt(outside, return_indices=True)
    return full[jj, ii]


def _fill_outside(grid, values) -> np.ndarray:
    """Full-rectangle values, outside cells from their nearest medium cell.

    The nearest-cell choice breaks ties one-sidedly, so the fill is averaged
    with its mirror image: a (anti)symmetric field stays exactly so.
    """
    full = grid.to_full(values)
    outside = ~grid.mask
    a = _nearest_fill(full, outside)
    b = _nearest_fill(full[:, ::-1], outside[:, ::-1])[:, ::-1]
    return 0.5 * (a + b)


def interpolate_state(coarse_model, coarse: State, fine_model) -> State:
    """The coarse state's unknowns on the fine model's cells (fluxes from the
    face velocities); the fine model's given fields are its own."""
    cg, fg = coarse_model.grid, fine_model.grid
    x, y = (np.asarray(c) for c in fg.mesh.cellCenters)

    def move(values):
        return bilinear(np.asarray(cg.x), np.asarray(cg.y), _fill_outside(cg, values), x, y)

    state = fine_model.initial_state()
    for unknown in fine_model.unknowns:
        if unknown.name in coarse:
            state[unknown.name] = move(coarse[unknown.name])
    state.flux = fine_model.disc.velocity_flux(state["vx"], state["vy"])
    return state


def coarse_levels(geometry, n: int, user_mask: bool, coarsest: int = 20) -> list[int]:
    """Grid sizes near n/2, n/4, ... (coarsest first), each one a grid the scene accepts.

    A level is the n nearest to the target (the smaller on a tie) among those
    that represent the shape (``gridcheck.is_good_n``; any n that fits the
    rectangle for a user mask), at least ``coarsest`` and at most 3/4 of the
    next finer level.  Halving stops once the target falls below 25.
    """
    if not user_mask:
        good = lambda m: is_good_n(geometry, m)
    else:
        good = lambda m: _fits(geometry, m)
    levels, finer = [], n
    while finer / 2 >= 25:
        allowed = range(coarsest, int(0.75 * finer) + 1)
        # outward from the target, the smaller first on a tie
        by_distance = sorted(allowed, key=lambda m: (abs(m - finer / 2), m))
        finer = next((m for m in by_distance if good(m)), None)
        if finer is None:
            break
        levels.append(finer)
    return levels[::-1]


def _fits(geometry, n: int) -> bool:
    try:
        full_grid_size(2 * geometry.L, n, "2L")
        full_grid_size(geometry.H, n, "H")
    except GeometryError:
        return False
    return True
