"""A manufactured solution on the funnel mask with variable viscosity.

    vx = sin(pi x) cos(pi y),  vy = -cos(pi x) sin(pi y)   (divergence free)
    p  = cos(pi x) y,          J  = 1 + (1 + sin 2x)(1 + y^2) / 2,  eta(J) = J

The body force ``f = (v . grad) v + grad p - div(eta (grad v + grad v^T))``
is derived symbolically (sympy); every exterior face carries the exact
velocity (a closed domain, pressure fixed by its zero mean).  Expected
orders: 2 for velocity in Stokes flow, 1 with (upwind) inertia, about 1.5-2
for the pressure in L2.
"""

from __future__ import annotations

import functools
import time

import numpy as np

__all__ = ["manufactured_errors", "manufactured_model"]


@functools.lru_cache(maxsize=4)
def _fields(inertia: bool):
    import sympy as sp
    X, Y = sp.symbols("x y")
    U = sp.sin(sp.pi * X) * sp.cos(sp.pi * Y)
    W = -sp.cos(sp.pi * X) * sp.sin(sp.pi * Y)
    P = sp.cos(sp.pi * X) * Y
    J = 1 + sp.Rational(1, 2) * (1 + sp.sin(2 * X)) * (1 + Y ** 2)
    eta = J
    vel, xs = (U, W), (X, Y)
    force = []
    for i in range(2):
        stress = sum(sp.diff(eta * (sp.diff(vel[i], xs[j]) + sp.diff(vel[j], xs[i])), xs[j])
                     for j in range(2))
        conv = U * sp.diff(vel[i], X) + W * sp.diff(vel[i], Y) if inertia else 0
        force.append(sp.lambdify((X, Y), conv - stress + sp.diff(P, xs[i]), "numpy"))
    exact = [sp.lambdify((X, Y), e, "numpy") for e in (U, W, P, J)]
    return exact, force


def identity_law(J):
    """eta(J) = J."""
    return J


def manufactured_model(n: int, *, inertia: bool = False, transpose: bool = True,
                       solver: str = "coupled"):
    """The model of the manufactured problem on the paper's funnel mask, and
    the exact (vx, vy, p, J) as functions of (x, y)."""
    import fipymodel as fm
    exact, (fx, fy) = _fields(bool(inertia))
    fu, fw, fp, fJ = exact
    # a closed box with exact wall values: any mask will do, so any n (allow_inexact_grid)
    sc = fm.scene("funnel-newtonian", n=n, viscosity=identity_law, g=0.0, inertia=inertia,
                  allow_inexact_grid=True,
                  J_field=lambda x, y: fJ(x, y) + 0 * x, solver=solver, max_iterations=100000)

    def body(grid):
        x, y = (np.asarray(c) for c in grid.mesh.cellCenters)
        return np.array([fx(x, y), fy(x, y)])

    def wall_velocity(grid):
        x, y = (np.asarray(c) for c in grid.mesh.faceCenters)
        return np.array([fu(x, y), fw(x, y)])

    model = fm.Model(sc, body_force=body, wall_velocity=wall_velocity,
                     open_faces=lambda grid: np.zeros(grid.mesh.numberOfFaces, bool),
                     transpose_term=transpose)
    return model, exact


def manufactured_errors(n: int, *, inertia: bool = False, transpose: bool = True,
                        solver: str = "coupled") -> dict:
    """Relative L2 errors of velocity and (mean-free) pressure, and the wall time."""
    import fipymodel as fm
    t0 = time.perf_counter()
    model, (fu, fw, fp, _) = manufactured_model(n, inertia=inertia, transpose=transpose,
                                                solver=solver)
    state, info = fm.solve_steady(model)
    wall = time.perf_counter() - t0
    x, y = (np.asarray(c) for c in model.grid.mesh.cellCenters)
    ue, we, pe = fu(x, y), fw(x, y), fp(x, y)
    ev = np.sqrt(np.sum((state["vx"] - ue) ** 2 + (state["vy"] - we) ** 2)
                 / np.sum(ue ** 2 + we ** 2))
    dp = (state["p"] - state["p"].mean()) - (pe - pe.mean())
    ep = np.sqrt(np.sum(dp ** 2) / np.sum((pe - pe.mean()) ** 2))
    return {"velocity": float(ev), "pressure": float(ep), "wall_time_s": wall,
            "reason": info.reason, "variable_viscosity": model.flow.variable_viscosity,
            "closed": model.disc.closed}
