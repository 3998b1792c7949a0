"""Manufactured solutions on an axisymmetric section of the funnel (docs/model.md
section 13): x is the radius r, y the axial z, no swirl.

    0 = -grad p + div(eta (grad v + grad v^T)) + f,    eta(J) = J,
    r:  div(tau)_r = (1/r) d/dr(r tau_rr) + d tau_rz/dz - tau_thth / r,  tau_thth = 2 eta v_r / r
    z:  div(tau)_z = (1/r) d/dr(r tau_rz) + d tau_zz/dz
    (1/r) d(r v_r)/dr + dv_z/dz = 0

The velocity comes from a Stokes stream function, v_r = -(1/r) dpsi/dz,
v_z = (1/r) dpsi/dr (divergence free), psi ~ r^2 at the axis (v_r odd, ~ r;
v_z even); p and J are even in r.  The body force is derived symbolically.

* ``closed``: psi = (1 - cos(pi r)) sin(pi z) / pi^2 (the midpoint face fluxes of
  its velocity are its exact fluxes times one factor, so they sum to zero over
  the closed box exactly, as the discrete continuity needs), p = cos(pi r) z,
  J = 1 + (1 + cos(pi r))(1 + z^2) / 2, J prescribed (``J_field``); the exact
  velocity on every exterior face (closed box, pressure by its zero mean).
* ``transported``: J solved by its own balance, v . grad J = chi, with the
  callable production law chi = v . grad J_m + R (J_m - J) of the cell centres;
  the funnel's inlet (J = J0, p = p0, dv/dn = 0) and outlet (p = 0, dv/dn = 0)
  are open.  J's walls carry no flux, so the velocity lives in a core r < r0 = L0
  (smooth, s = 1 - r^2 / r0^2, zero beyond):
  psi = W r0^2 (s^(k+1) - 1) / (2 (k+1)) + B r^2 s^k q(z), q = z - sin(2 pi z) / (2 pi)
  (q' = q'' = 0 at z = 0, H: the open faces' conditions hold exactly),
  p = z + z (1 - z) cos(pi r), J_m = J0 + (1 - z^2)(1 + cos(pi r)) / 2.
"""

from __future__ import annotations

import functools

import numpy as np

from fipymodel.model import Model
from fipymodel.scenes.scene import scene
from fipymodel.verification.manufactured import (closed_box_model, identity_law, on_cells,
                                                 on_faces, solved_errors)

__all__ = ["axisymmetric_errors", "axisymmetric_fields", "axisymmetric_model",
           "cylindrical_stress_divergence", "stream_velocity", "transported_errors",
           "transported_model", "CORE", "CORE_POWER", "J0", "RELAXATION"]

#: the core flow's smoothness s^k, the inflow J and chi's relaxation rate R
CORE_POWER, J0, RELAXATION = 5, 2.0, 1.0
#: the core flow's through-flow speed W and the amplitude B of its z-dependent part
THROUGH, STREAM_B = 1.0, 0.25
#: the funnel's outlet radius L0 of the transported problem, also the core's radius r0
CORE = 0.4


def cylindrical_stress_divergence(eta, velocity, xs, hoop: bool = True) -> list:
    """``div(eta (grad v + grad v^T))`` in (r, z) without swirl, with the hoop stress
    (``hoop=False`` leaves -tau_thth / r out, to show what it does)."""
    import sympy as sp
    (R, Z), (u, w) = xs, velocity
    t_rr, t_zz = 2 * eta * sp.diff(u, R), 2 * eta * sp.diff(w, Z)
    t_rz = eta * (sp.diff(u, Z) + sp.diff(w, R))
    t_hoop = 2 * eta * u / R if hoop else 0
    return [sp.diff(R * t_rr, R) / R + sp.diff(t_rz, Z) - t_hoop / R,
            sp.diff(R * t_rz, R) / R + sp.diff(t_zz, Z)]


def stream_velocity(psi, xs) -> tuple:
    """``(v_r, v_z) = (-(1/r) dpsi/dz, (1/r) dpsi/dr)``, the 1/r cancelled (finite on the axis)."""
    import sympy as sp
    R, Z = xs
    return (sp.cancel(sp.expand(-sp.diff(psi, Z) / R)),
            sp.cancel(sp.expand(sp.diff(psi, R) / R)))


def _force(velocity, P, eta, xs, inertia: bool = False):
    """``f = (v . grad) v + grad p - div(tau)`` as two sympy expressions (no swirl: no
    v_theta^2 / r)."""
    import sympy as sp
    stress = cylindrical_stress_divergence(eta, velocity, xs)
    conv = [sum(v * sp.diff(c, x) for v, x in zip(velocity, xs)) if inertia else 0
            for c in velocity]
    return [a + sp.diff(P, x) - s for a, x, s in zip(conv, xs, stress)]


def axisymmetric_fields():
    """The symbols ``(r, z)`` (named x, y: the grid's) and the closed problem's exact
    ``(v_r, v_z, p, J)`` as sympy expressions."""
    import sympy as sp
    R, Z = sp.symbols("x y")
    # psi = (1 - cos(pi r)) sin(pi z) / pi^2, its 1/r written with sinc (finite on the axis)
    U = -sp.sin(sp.pi * R / 2) * sp.sinc(sp.pi * R / 2) * sp.cos(sp.pi * Z)
    W = sp.sinc(sp.pi * R) * sp.sin(sp.pi * Z)
    P = sp.cos(sp.pi * R) * Z
    J = 1 + (1 + sp.cos(sp.pi * R)) * (1 + Z ** 2) / 2
    return (R, Z), (U, W, P, J)


@functools.lru_cache(maxsize=2)
def _closed_fields(inertia: bool = False):
    """The exact (v_r, v_z, p, J) and the force of the closed problem, numpy callables."""
    import sympy as sp
    xs, (U, W, P, J) = axisymmetric_fields()
    num = lambda e: sp.lambdify(xs, e, "numpy")
    force = _force((U, W), P, J, xs, inertia)
    return [num(e) for e in (U, W, P, J)], [num(e) for e in force]


def axisymmetric_model(n: int, *, inertia: bool = False, solver: str = "coupled",
                       **model_extras):
    """The closed problem's Model (n even: L n an integer) and the exact (v_r, v_z, p, J);
    the Model decides its terms (eta = J varies: the transpose term, hoop factor 2)."""
    exact, force = _closed_fields(bool(inertia))
    fu, fw, _, fJ = exact
    model = closed_box_model(n, (fu, fw), force, fJ,
                             scene_changes=dict(geometry="axisymmetric", solver=solver,
                                                inertia=inertia),
                             **model_extras)
    return model, exact


def axisymmetric_errors(n: int, **options) -> dict:
    """Relative L2 errors of velocity and (mean-free) pressure of the closed problem,
    the solve's reason, residuals and wall time, and the hoop factor assembled."""
    model, (fu, fw, fp, _) = axisymmetric_model(n, **options)
    return {**solved_errors(model, (fu, fw, fp)), "hoop_factor": model.flow.hoop_factor(),
            "transpose_term": model.flow.transpose_term}


def _cut(f, r0: float):
    """``f`` inside the core r < r0, 0 beyond (the core flow's support)."""
    return lambda x, y: np.where(x < r0, f(np.minimum(x, r0), y), 0.0)


@functools.lru_cache(maxsize=4)
def _transported_fields(r0: float, k: int, j0: float, rate: float):
    """The exact (v_r, v_z, p, J), the force and the production law's source
    ``v . grad J_m`` of the transported problem, numpy callables of (r, z)."""
    import sympy as sp
    R, Z = xs = sp.symbols("x y")
    s = 1 - R ** 2 / sp.Float(r0) ** 2
    q = Z - sp.sin(2 * sp.pi * Z) / (2 * sp.pi)
    psi = (THROUGH * sp.Float(r0) ** 2 * (s ** (k + 1) - 1) / (2 * (k + 1))
           + STREAM_B * R ** 2 * s ** k * q)
    U, W = stream_velocity(psi, xs)
    P = Z + Z * (1 - Z) * sp.cos(sp.pi * R)
    J = j0 + (1 - Z ** 2) * (1 + sp.cos(sp.pi * R)) / 2
    viscous = [-f for f in cylindrical_stress_divergence(J, (U, W), xs)]
    convection = U * sp.diff(J, R) + W * sp.diff(J, Z)
    num = lambda e: sp.lambdify(xs, e, "numpy")
    grad_p = [num(sp.diff(P, x)) for x in xs]
    force = [lambda x, y, g=g, f=_cut(num(v), r0): g(x, y) + 0 * x + f(x, y)
             for g, v in zip(grad_p, viscous)]
    exact = [_cut(num(U), r0), _cut(num(W), r0), num(P), num(J)]
    return exact, force, _cut(num(convection), r0)


def transported_model(n: int, *, scheme: str = "tvd", solver: str = "coupled",
                      rate: float = RELAXATION, k: int = CORE_POWER, L0: float = CORE,
                      **model_extras):
    """The transported problem's Model on the funnel (outlet radius L0 = r0) and the
    exact (v_r, v_z, p, J): chi(J, p) = v . grad J_m + R (J_m - J) at the cell centres."""
    base = scene("funnel-newtonian", geometry="axisymmetric", L0=L0,
                 allow_inexact_grid=True)
    exact, force, convection = _transported_fields(base.L0, k, J0, float(rate))
    fu, fw, fp, fJ = exact
    holder = {}

    def chi(J, p):
        """v . grad J_m + R (J_m - J) at the cell centres."""
        x, y = holder["centres"]
        return convection(x, y) + rate * (fJ(x, y) - J)

    sc = base.replace(n=n, viscosity=identity_law, g=0.0, grinding=chi, J0=J0,
                      p0=float(fp(0.0, base.H)), scheme=scheme, solver=solver,
                      grid_sequencing=False)            # chi knows the centres of one grid
    model = Model(sc, body_force=on_cells(lambda x, y: np.array([f(x, y) for f in force])),
                  wall_velocity=on_faces(lambda x, y: np.array([fu(x, y), fw(x, y)])),
                  **model_extras)
    holder["centres"] = tuple(np.asarray(c) for c in model.grid.mesh.cellCenters)
    return model, exact


def transported_errors(n: int, **options) -> dict:
    """Relative L2 errors of velocity, pressure (its level fixed by the open faces: not
    mean-free in truth, measured mean-free) and J of the transported problem."""
    model, (fu, fw, fp, fJ) = transported_model(n, **options)
    return {**solved_errors(model, (fu, fw, fp), {"J": fJ}),
            "microinertia": model.balance("microinertia") is not None}
