"""Grid sequencing: start a fine steady solve from the coarse solution.

Newton converges in a few iterations from a good first guess; the coarse
grid (n/2, a quarter of the cells) costs a fraction of one fine iteration.
Fields move between masked grids by bilinear interpolation on the full
rectangles (cells outside the coarse medium take their nearest medium
neighbour first).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage
from scipy.interpolate import RegularGridInterpolator

from .flow import FlowState
from .geometry import GeometryError

__all__ = ["interpolate_state", "coarse_levels"]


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


def interpolate_state(coarse_model, coarse: FlowState, fine_model) -> FlowState:
    """The coarse state on the fine model's cells (fluxes from the face velocities)."""
    cg, fg = coarse_model.grid, fine_model.grid
    x, y = (np.asarray(c) for c in fg.mesh.cellCenters)
    points = np.column_stack([y, x])

    def move(values):
        f = RegularGridInterpolator((cg.y, cg.x), _fill_outside(cg, values),
                                    bounds_error=False, fill_value=None)
        return f(points)

    state = fine_model.disc.zero_state()
    state.u, state.w, state.p = move(coarse.u), move(coarse.w), move(coarse.p)
    if coarse.J is not None:
        state.J = move(coarse.J)
    elif fine_model.micro is not None:
        state.J = np.full(fine_model.disc.nc, fine_model.scene.J0)
    disc = fine_model.disc
    state.flux = disc._flux_u(state.u) + disc._flux_w(state.w)
    return state


def coarse_levels(scene, coarsest: int = 25) -> list[int]:
    """Grid sizes n/2, n/4, ... (coarsest first) that are valid for the scene."""
    from .mesh import build_grid
    levels, n = [], scene.n
    while n % 2 == 0 and n // 2 >= coarsest:
        n //= 2
        try:
            build_grid(scene.geometry, n, inside=scene.mask)
        except GeometryError:
            break
        levels.append(n)
    return levels[::-1]
