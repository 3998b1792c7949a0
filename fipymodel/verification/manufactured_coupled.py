"""A manufactured solution of spin and energy together on the funnel mask
(docs/model.md sections 9 and 10): every coupling of the steady model at once.

Stokes, s = 0, J prescribed (no grinding), kappa > 0, gamma > 0, energy on
with thermal thinning, eta(J, T) = J exp(-beta T):

    0 = -grad p + div(eta (grad v + grad v^T)) + kappa lap v + kappa rot omega + f
    0 = gamma lap omega + kappa (curl v - 2 omega) + m
    v . grad T = (1/Pe) lap T + Ec Phi + q
    Phi = (2 eta + kappa) D:D + 2 kappa (curl(v)/2 - omega)^2 + gamma |grad omega|^2

The flow fields (vx, vy, p, J) are those of
:mod:`fipymodel.verification.manufactured`, omega that of
:mod:`~fipymodel.verification.manufactured_micropolar` and T that of
:mod:`~fipymodel.verification.manufactured_thermal`.  So omega acts on v
(kappa rot omega) and v on omega (kappa curl v), v and omega heat T (all three
parts of Phi), and T acts on v through eta (exp(-beta T)), which also weighs
the dissipation.  The body force f, the couple m and the heat source q are
derived symbolically (sympy); every exterior face carries the exact velocity,
omega and T (a closed box).

Unlike :func:`fipymodel.verification.manufactured.manufactured_model`, the
Model is left to decide which terms it assembles (no ``transpose_term``
passed): the transpose viscous term div(eta (grad v)^T) is checked as the
model's own assembly by need chooses it.  Expected orders: 2 for velocity,
omega and T (central viscous and spin fluxes, TVD convection of T), 1.5-2 for
the pressure in L2.
"""

from __future__ import annotations

import functools

from fipymodel.verification.manufactured import (closed_box_model, flow_fields, on_cells,
                                                 on_faces, solved_errors, stress_divergence)
from fipymodel.verification.manufactured_micropolar import GAMMA, KAPPA
from fipymodel.verification.manufactured_thermal import BETA, EC, PE

__all__ = ["coupled_errors", "coupled_model", "DISSIPATION_PARTS",
           "KAPPA", "GAMMA", "PE", "EC", "BETA"]

#: the parts of Phi as the code defines them (balances/dissipation.py)
DISSIPATION_PARTS = ("viscous", "vortex-strain", "rotation", "spin-gradient")


def _symbolic():
    """The sympy symbols and exact fields (vx, vy, p, J, omega, T)."""
    import sympy as sp
    (X, Y), (U, W, P, J) = flow_fields()
    omega = sp.sin(sp.pi * X) * sp.sin(sp.pi * Y) + X * (1 + Y) / 2
    T = sp.Rational(1, 2) + (1 + Y) * sp.cos(sp.pi * X) / 2 + X * Y / 2
    return (X, Y), (U, W, P, J, omega, T)


@functools.lru_cache(maxsize=16)
def _fields(kappa: float, gamma: float, pe: float, ec: float, beta: float,
            parts: tuple[str, ...], signs: tuple[float, float]):
    """The exact (vx, vy, p, J, omega, T), the body force (fx, fy), the couple m
    and the heat source q as numpy callables; ``parts`` are the parts of Phi
    put into q, ``signs`` multiply kappa rot omega (in f) and kappa curl v (in m)."""
    import sympy as sp
    (X, Y), (U, W, P, J, omega, T) = _symbolic()
    xs = (X, Y)
    eta = J * sp.exp(-beta * T)
    lap = lambda e: sp.diff(e, X, 2) + sp.diff(e, Y, 2)
    stress = stress_divergence(eta, (U, W), xs)
    rot = (sp.diff(omega, Y), -sp.diff(omega, X))
    force = [sp.diff(P, xs[i]) - stress[i] - kappa * lap(v) - signs[0] * kappa * rot[i]
             for i, v in enumerate((U, W))]
    curl = sp.diff(W, X) - sp.diff(U, Y)
    couple = -gamma * lap(omega) - kappa * (signs[1] * curl - 2 * omega)
    ux, uy, wx, wy = sp.diff(U, X), sp.diff(U, Y), sp.diff(W, X), sp.diff(W, Y)
    strain = ux ** 2 + wy ** 2 + (uy + wx) ** 2 / 2                    # D:D
    phi_parts = {"viscous": 2 * eta * strain, "vortex-strain": kappa * strain,
                 "rotation": 2 * kappa * (curl / 2 - omega) ** 2,
                 "spin-gradient": gamma * (sp.diff(omega, X) ** 2 + sp.diff(omega, Y) ** 2)}
    phi = sum(phi_parts[name] for name in parts)
    heat = U * sp.diff(T, X) + W * sp.diff(T, Y) - lap(T) / pe - ec * phi
    num = lambda e: sp.lambdify((X, Y), e, "numpy")
    return ([num(e) for e in (U, W, P, J, omega, T)], [num(e) for e in force],
            num(couple), num(heat))


def coupled_model(n: int, *, kappa: float = KAPPA, gamma: float = GAMMA, pe: float = PE,
                  ec: float = EC, beta: float = BETA, scheme: str = "tvd",
                  parts: tuple[str, ...] = DISSIPATION_PARTS,
                  signs: tuple[float, float] = (1.0, 1.0), solver: str = "coupled",
                  **model_extras):
    """The model of the coupled manufactured problem and the exact
    (vx, vy, p, J, omega, T) as functions of (x, y).

    The Model decides its terms; ``model_extras`` go to :class:`fipymodel.Model`
    (``transpose_term=False`` forces the transpose viscous term out, to show
    that the check catches a model that forgets it).  To show that the check
    can fail: ``parts`` = ("viscous",) derives q with Phi = 2 eta D:D only (as
    an energy balance without the micropolar dissipation would see);
    ``signs`` as in :func:`~fipymodel.verification.manufactured_micropolar.micropolar_model`.
    """
    unknown = set(parts) - set(DISSIPATION_PARTS)
    if unknown:
        raise ValueError(f"unknown dissipation parts {sorted(unknown)}; "
                         f"known: {DISSIPATION_PARTS}")
    exact, force, m, q = _fields(float(kappa), float(gamma), float(pe), float(ec),
                                 float(beta), tuple(parts), tuple(map(float, signs)))
    fu, fw, _, fJ, fo, fT = exact
    model = closed_box_model(
        n, (fu, fw), force, fJ,
        scene_changes=dict(kappa=kappa, gamma=gamma, s=0.0, spin_walls="zero",
                           energy=True, Pe=pe, Ec=ec, beta=beta, thermal_scheme=scheme,
                           solver=solver),
        spin_source=on_cells(m), spin_wall_value=on_faces(fo),
        heat_source=on_cells(q), heat_wall_value=on_faces(fT), **model_extras)
    return model, exact


def coupled_errors(n: int, **options) -> dict:
    """Relative L2 errors of velocity, (mean-free) pressure, omega and T at the
    cell centres, the wall time, the solve's reason and residuals, and what the
    model assembled (``options``: those of :func:`coupled_model`)."""
    model, (fu, fw, fp, _, fo, fT) = coupled_model(n, **options)
    out = solved_errors(model, (fu, fw, fp), {"omega": fo, "T": fT})
    return {**out, "spin": model.balance("spin") is not None,
            "energy": model.balance("energy") is not None,
            "thermal_viscosity": "T" in model.flow.viscosity.arguments,
            "transpose_term": model.flow.transpose_term}
