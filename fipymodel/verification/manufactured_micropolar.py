"""A manufactured solution of the micropolar medium on the funnel mask (docs/model.md section 9).

Stokes, s = 0, kappa > 0, J prescribed (no grinding) so that eta(J) = J varies:

    0 = -grad p + div(eta (grad v + grad v^T)) + kappa lap v + kappa rot omega + f
    0 = gamma lap omega + kappa (curl v - 2 omega) + m

with rot omega = (d omega/dy, -d omega/dx) and curl v = d vy/dx - d vx/dy.
The flow fields (vx, vy, p, J) are those of
:mod:`fipymodel.verification.manufactured`, and

    omega = sin(pi x) sin(pi y) + x (1 + y) / 2

(not curl(v)/2 = pi sin(pi x) sin(pi y), so both coupling terms act).  The body
force f and the couple m are derived symbolically (sympy); every exterior face
carries the exact velocity and the exact omega (``spin_walls = "zero"`` with
``spin_wall_value``), a closed box.  Expected order 2 for velocity and omega.
"""

from __future__ import annotations

import functools

from fipymodel.verification.manufactured import (closed_box_model, flow_fields, on_cells,
                                                 on_faces, solved_errors, stress_divergence)

__all__ = ["micropolar_errors", "micropolar_model", "KAPPA", "GAMMA"]

#: vortex viscosity (of the order of eta = J, 1.1 ... 2.8 on the funnel)
KAPPA = 1.0
#: spin-gradient viscosity: N = sqrt(kappa (2 eta + kappa) / (gamma (eta + kappa))) is
#: 3.9 ... 4.2 for eta = 1.1 ... 2.8: a micropolar length 1/N of about 0.25 (resolved from n = 10)
GAMMA = 0.1


@functools.lru_cache(maxsize=8)
def _fields(kappa: float, gamma: float, signs: tuple[float, float]):
    """The exact (vx, vy, p, J, omega), the body force (fx, fy) and the couple m,
    as numpy callables; ``signs`` multiply kappa rot omega and kappa curl v."""
    import sympy as sp
    (X, Y), (U, W, P, J) = flow_fields()
    xs = (X, Y)
    omega = sp.sin(sp.pi * X) * sp.sin(sp.pi * Y) + X * (1 + Y) / 2
    stress = stress_divergence(J, (U, W), xs)            # eta(J) = J
    lap = lambda e: sp.diff(e, X, 2) + sp.diff(e, Y, 2)
    rot = (sp.diff(omega, Y), -sp.diff(omega, X))
    force = [sp.diff(P, xs[i]) - stress[i] - kappa * lap(v) - signs[0] * kappa * rot[i]
             for i, v in enumerate((U, W))]
    curl = sp.diff(W, X) - sp.diff(U, Y)
    couple = -gamma * lap(omega) - kappa * (signs[1] * curl - 2 * omega)
    num = lambda e: sp.lambdify((X, Y), e, "numpy")
    return [num(e) for e in (U, W, P, J, omega)], [num(e) for e in force], num(couple)


def micropolar_model(n: int, *, kappa: float = KAPPA, gamma: float = GAMMA,
                     couple: bool = True, signs: tuple[float, float] = (1.0, 1.0),
                     solver: str = "coupled"):
    """The model of the micropolar manufactured problem and the exact
    (vx, vy, p, J, omega) as functions of (x, y).

    To show that the check can fail: ``couple=False`` drops the couple m;
    ``signs = (-1, 1)`` or ``(1, -1)`` derive f or m with the wrong sign of
    kappa rot omega or kappa curl v (as a sign error in the discretisation would).
    """
    exact, force, m = _fields(float(kappa), float(gamma), tuple(map(float, signs)))
    fu, fw, _, fJ, fo = exact

    model = closed_box_model(n, (fu, fw), force, fJ,
                             scene_changes=dict(kappa=kappa, gamma=gamma, s=0.0,
                                                spin_walls="zero", solver=solver),
                             spin_source=on_cells(m, couple),
                             spin_wall_value=on_faces(fo))
    return model, exact


def micropolar_errors(n: int, **options) -> dict:
    """Relative L2 errors of velocity, (mean-free) pressure and omega at the
    cell centres, the wall time and the solve's reason (``options``: those of
    :func:`micropolar_model`)."""
    model, (fu, fw, fp, _, fo) = micropolar_model(n, **options)
    out = solved_errors(model, (fu, fw, fp), {"omega": fo})
    return {**out, "spin": model.balance("spin") is not None}
