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

from fipymodel.model import Model
from fipymodel.runner import solve_steady
from fipymodel.scenes.scene import scene

__all__ = ["closed_box_model", "flow_errors", "flow_fields", "manufactured_errors",
           "manufactured_model", "stress_divergence"]


def flow_fields():
    """The symbols ``(x, y)`` and the exact fields ``(vx, vy, p, J)`` as sympy expressions."""
    import sympy as sp
    X, Y = sp.symbols("x y")
    U = sp.sin(sp.pi * X) * sp.cos(sp.pi * Y)
    W = -sp.cos(sp.pi * X) * sp.sin(sp.pi * Y)
    P = sp.cos(sp.pi * X) * Y
    J = 1 + sp.Rational(1, 2) * (1 + sp.sin(2 * X)) * (1 + Y ** 2)
    return (X, Y), (U, W, P, J)


def stress_divergence(eta, velocity, xs) -> list:
    """``div(eta (grad v + grad v^T))`` as two sympy expressions."""
    import sympy as sp
    return [sum(sp.diff(eta * (sp.diff(velocity[i], xs[j]) + sp.diff(velocity[j], xs[i])),
                        xs[j]) for j in range(2)) for i in range(2)]


@functools.lru_cache(maxsize=4)
def _fields(inertia: bool):
    import sympy as sp
    (X, Y), (U, W, P, J) = flow_fields()
    vel, xs = (U, W), (X, Y)
    stress = stress_divergence(J, vel, xs)         # eta(J) = J
    force = []
    for i in range(2):
        conv = U * sp.diff(vel[i], X) + W * sp.diff(vel[i], Y) if inertia else 0
        force.append(sp.lambdify((X, Y), conv - stress[i] + sp.diff(P, xs[i]), "numpy"))
    exact = [sp.lambdify((X, Y), e, "numpy") for e in (U, W, P, J)]
    return exact, force


def identity_law(J):
    """eta(J) = J."""
    return J


def closed_box_model(n: int, velocity, force, J, *, scene_changes: dict | None = None,
                     **model_extras):
    """The funnel mask as a closed box with eta(J) = J (unless ``scene_changes`` give
    another viscosity): the exact ``velocity`` (vx, vy) on every exterior face, the
    body ``force`` (fx, fy) and the prescribed ``J`` (callables of x, y);
    ``scene_changes`` go to the scene, ``model_extras`` to :class:`fipymodel.Model`."""
    (fu, fw), (fx, fy) = velocity, force
    # a closed box with exact wall values: any mask will do, so any n (allow_inexact_grid)
    settings = dict(viscosity=identity_law, g=0.0, allow_inexact_grid=True,
                    J_field=lambda x, y: J(x, y) + 0 * x, max_iterations=100000)
    sc = scene("funnel-newtonian", n=n, **{**settings, **(scene_changes or {})})

    def body(grid):
        x, y = (np.asarray(c) for c in grid.mesh.cellCenters)
        return np.array([fx(x, y), fy(x, y)])

    def wall_velocity(grid):
        x, y = (np.asarray(c) for c in grid.mesh.faceCenters)
        return np.array([fu(x, y), fw(x, y)])

    return Model(sc, body_force=body, wall_velocity=wall_velocity,
                 open_faces=lambda grid: np.zeros(grid.mesh.numberOfFaces, bool),
                 **model_extras)


def manufactured_model(n: int, *, inertia: bool = False, transpose: bool = True,
                       solver: str = "coupled"):
    """The model of the manufactured problem on the paper's funnel mask, and
    the exact (vx, vy, p, J) as functions of (x, y)."""
    exact, force = _fields(bool(inertia))
    fu, fw, fp, fJ = exact
    model = closed_box_model(n, (fu, fw), force, fJ,
                             scene_changes=dict(inertia=inertia, solver=solver),
                             transpose_term=transpose)
    return model, exact


def flow_errors(model, state, exact) -> tuple[float, float]:
    """Relative L2 errors of velocity and of the mean-free pressure against
    the exact ``(vx, vy, p)`` (callables of x, y) at the cell centres."""
    fu, fw, fp = exact
    x, y = (np.asarray(c) for c in model.grid.mesh.cellCenters)
    ue, we, pe = fu(x, y), fw(x, y), fp(x, y)
    ev = np.sqrt(np.sum((state["vx"] - ue) ** 2 + (state["vy"] - we) ** 2)
                 / np.sum(ue ** 2 + we ** 2))
    dp = (state["p"] - state["p"].mean()) - (pe - pe.mean())
    ep = np.sqrt(np.sum(dp ** 2) / np.sum((pe - pe.mean()) ** 2))
    return float(ev), float(ep)


def on_cells(f, active: bool = True):
    """``grid -> f(cell centres)`` (zeros if not ``active``): a Model hook's callable."""
    def values(grid):
        x, y = (np.asarray(c) for c in grid.mesh.cellCenters)
        return f(x, y) if active else np.zeros_like(x)
    return values


def on_faces(f):
    """``grid -> f(face centres)``: a Model hook's callable (wall values)."""
    def values(grid):
        x, y = (np.asarray(c) for c in grid.mesh.faceCenters)
        return f(x, y)
    return values


def solved_errors(model, exact, fields: dict | None = None) -> dict:
    """Solve ``model`` and measure it: the relative L2 errors of velocity, the
    mean-free pressure (``exact`` = (vx, vy, p) callables) and of each of
    ``fields`` (name -> exact callable) at the cell centres, the wall time, the
    reason, the residuals and whether the viscosity varies and the box is closed."""
    t0 = time.perf_counter()
    state, info = solve_steady(model)
    wall = time.perf_counter() - t0
    ev, ep = flow_errors(model, state, exact)
    x, y = (np.asarray(c) for c in model.grid.mesh.cellCenters)
    out = {"velocity": ev, "pressure": ep, "wall_time_s": wall, "reason": info.reason,
           "residuals": dict(info.residuals),
           "variable_viscosity": model.flow.variable_viscosity, "closed": model.disc.closed}
    for name, f in (fields or {}).items():
        e = f(x, y)
        out[name] = float(np.sqrt(np.sum((state[name] - e) ** 2) / np.sum(e ** 2)))
    return out


def manufactured_errors(n: int, *, inertia: bool = False, transpose: bool = True,
                        solver: str = "coupled") -> dict:
    """Relative L2 errors of velocity and (mean-free) pressure, and the wall time."""
    t0 = time.perf_counter()
    model, (fu, fw, fp, _) = manufactured_model(n, inertia=inertia, transpose=transpose,
                                                solver=solver)
    state, info = solve_steady(model)
    wall = time.perf_counter() - t0
    ev, ep = flow_errors(model, state, (fu, fw, fp))
    return {"velocity": ev, "pressure": ep, "wall_time_s": wall,
            "reason": info.reason, "variable_viscosity": model.flow.variable_viscosity,
            "closed": model.disc.closed}
