"""A manufactured solution of the energy balance on the funnel mask (docs/model.md section 10).

Stokes, J prescribed (no grinding), the viscosity eta(J, T) = J exp(-beta T)
with beta > 0, and T convected by the Rhie-Chow fluxes:

    0 = -grad p + div(eta (grad v + grad v^T)) + f,   div v = 0
    v . grad T = (1/Pe) lap T + Ec Phi + q,           Phi = 2 eta D:D

The flow fields (vx, vy, p, J) are those of
:mod:`fipymodel.verification.manufactured`, and

    T = 1/2 + (1 + y) cos(pi x) / 2 + x y / 2

(0.5 ... 1.5 on the funnel, not zero on the walls, and not constant along the
streamlines of the two vortices, so convection acts).  The body force f and the
heat source q are derived symbolically (sympy); every exterior face carries the
exact velocity and the exact T (isothermal walls with ``heat_wall_value``), a
closed box.  Expected order 2 for velocity and for T with
``thermal_scheme = "tvd"`` (1 for T with upwind convection).
"""

from __future__ import annotations

import functools

from fipymodel.verification.manufactured import (closed_box_model, flow_fields, on_cells,
                                                 on_faces, solved_errors, stress_divergence)

__all__ = ["thermal_errors", "thermal_model", "PE", "EC", "BETA"]

#: Peclet number: with |v| <= 1 and |grad T| of order 1, convection (about 1.5)
#: outweighs conduction (1/Pe) lap T (about 0.25); cell Peclet number Pe h / 2 = 1 at n = 10
PE = 20.0
#: Eckert number: Ec Phi is 0 ... 4 (Phi = 2 eta D:D up to about 40), of the order of convection
EC = 0.1
#: thermal thinning: exp(-beta T) is 0.47 ... 0.78 for T in 0.5 ... 1.5
BETA = 0.5


@functools.lru_cache(maxsize=8)
def _fields(pe: float, ec: float, beta: float):
    """The exact (vx, vy, p, J, T), the body force (fx, fy) and the heat source q
    as numpy callables."""
    import sympy as sp
    (X, Y), (U, W, P, J) = flow_fields()
    xs = (X, Y)
    T = sp.Rational(1, 2) + (1 + Y) * sp.cos(sp.pi * X) / 2 + X * Y / 2
    eta = J * sp.exp(-beta * T)
    stress = stress_divergence(eta, (U, W), xs)
    force = [sp.diff(P, xs[i]) - stress[i] for i in range(2)]
    ux, uy, wx, wy = sp.diff(U, X), sp.diff(U, Y), sp.diff(W, X), sp.diff(W, Y)
    phi = 2 * eta * (ux ** 2 + wy ** 2 + (uy + wx) ** 2 / 2)
    lap = sp.diff(T, X, 2) + sp.diff(T, Y, 2)
    heat = U * sp.diff(T, X) + W * sp.diff(T, Y) - lap / pe - ec * phi
    num = lambda e: sp.lambdify((X, Y), e, "numpy")
    return [num(e) for e in (U, W, P, J, T)], [num(e) for e in force], num(heat)


def thermal_model(n: int, *, pe: float = PE, ec: float = EC, beta: float = BETA,
                  scheme: str = "tvd", heat: bool = True, source_beta: float | None = None,
                  solver: str = "coupled"):
    """The model of the thermal manufactured problem and the exact
    (vx, vy, p, J, T) as functions of (x, y).

    To show that the check can fail: ``scheme = "upwind"`` convects T at
    first order; ``heat = False`` drops the heat source q; ``source_beta``
    (default ``beta``) derives f and q with another beta than the model's (as
    a flow that ignored exp(-beta T) would see).
    """
    exact, force, q = _fields(float(pe), float(ec),
                              float(beta if source_beta is None else source_beta))
    fu, fw, _, fJ, fT = exact

    model = closed_box_model(n, (fu, fw), force, fJ,
                             scene_changes=dict(energy=True, Pe=pe, Ec=ec, beta=beta,
                                                thermal_scheme=scheme, solver=solver),
                             heat_source=on_cells(q, heat),
                             heat_wall_value=on_faces(fT))
    return model, exact


def thermal_errors(n: int, **options) -> dict:
    """Relative L2 errors of velocity, (mean-free) pressure and T at the cell
    centres, the wall time and the solve's reason (``options``: those of
    :func:`thermal_model`)."""
    model, (fu, fw, fp, _, fT) = thermal_model(n, **options)
    out = solved_errors(model, (fu, fw, fp), {"T": fT})
    return {**out, "thermal_viscosity": "T" in model.flow.viscosity.arguments,
            "energy": model.balance("energy") is not None}
