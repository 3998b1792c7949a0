"""A manufactured solution of the micropolar medium on an axisymmetric section of the funnel
(docs/model.md sections 9 and 13): x is the radius r, y the axial z, no swirl, Stokes, s = 0.

In the code's form (omega is minus the azimuthal microrotation, the rotation about
e_r x e_z = -e_theta, so every equation keeps its plane form):

    0 = -grad p + div(eta (grad v + grad v^T)) + kappa vlap v + kappa rot omega + f
    0 = gamma (lap omega - omega / r^2) + kappa (curl v - 2 omega) + m

    div(tau)_r = (1/r) d(r tau_rr)/dr + d tau_rz/dz - tau_thth / r,  tau_thth = 2 eta v_r / r
    div(tau)_z = (1/r) d(r tau_rz)/dr + d tau_zz/dz
    vlap v     = (lap v_r - v_r / r^2, lap v_z),  lap = (1/r) d/dr(r d/dr) + d^2/dz^2
    rot omega  = (d omega/dz, -(1/r) d(r omega)/dr),   curl v = d v_z/dr - d v_r/dz

with eta(J) = J and J prescribed (no grinding).  The fields are regular on the axis:

    psi   = (1 - cos(pi r)) G(z) / pi^2,   G = sin(pi z) + cos(pi z) / 2
    v_r   = -(1/r) dpsi/dz = -(1 - cos(pi r)) G'(z) / (pi^2 r)   (odd, ~ r)
    v_z   =  (1/r) dpsi/dr = sin(pi r) G(z) / (pi r)              (even; divergence free)
    p     = cos(pi r) z,   J = 1 + (1 + cos(pi r)) (1 + z^2) / 2    (even)
    omega = r (cos(pi r) sin(pi z) + (1 + z) / 2)                     (odd, ~ r)

(omega is not curl(v)/2, so both coupling terms act).  psi is a product of one
trigonometric frequency in r (and a constant) and one in z: then the midpoint flux of
every face is its exact flux times one common factor (pi h / 2) / sin(pi h / 2), so the
closed box's wall fluxes sum to zero as the discrete continuity needs (with
psi = r^2 cos(pi r) sin(pi z) / pi they summed to -4.9e-4 at n = 10 and the continuity
residual stalled there: the mean-pressure multiplier takes it up, the residual does
not); v_r and v_z are evaluated through sinc (finite on the axis's faces).  f and m are
derived with sympy in cylindrical form; every exterior face carries the exact velocity and
the exact omega (``spin_walls = "zero"`` with ``spin_wall_value``): a closed box, pressure
by its zero mean.
Expected: velocity and omega second order.

To show that the check can fail, ``mutation`` assembles a wrong model (the package is not
changed; only this model's matrices):

* ``"no-omega-over-r2"``: the spin rows without gamma V omega / r^2 (the azimuthal
  omega's extra term; subtracted from the balance's operator and diffusion rows);
* ``"no-kappa-hoop"``: the radial momentum's hoop diagonal without kappa V / r^2
  (kappa vlap v's -kappa v_r / r^2);
* ``"rot-gradient"``: the radial part of rot omega as the gradient d omega/dr instead
  of (1/r) d(r omega)/dr (the Gauss sum less omega_P / r_P).
"""

from __future__ import annotations

import functools
import types

import numpy as np
import scipy.sparse as sp

from fipymodel.fv.operators import Affine
from fipymodel.verification.manufactured import (closed_box_model, on_cells, on_faces,
                                                 solved_errors)

__all__ = ["axisymmetric_spin_errors", "axisymmetric_spin_model", "cylindrical_fields",
           "KAPPA", "GAMMA", "MUTATIONS"]

#: vortex viscosity and spin-gradient viscosity, as on the plane funnel
#: (manufactured_micropolar: N = 3.9 ... 4.2 for eta = J = 1 ... 2)
KAPPA, GAMMA = 1.0, 0.1

#: the wrong models ``mutation`` can assemble
MUTATIONS = ("no-omega-over-r2", "no-kappa-hoop", "rot-gradient")


def cylindrical_fields():
    """The symbols (r, z) and the exact (v_r, v_z, p, J, omega) as sympy expressions
    (v_r, v_z with their 1/r: finite for r > 0, to differentiate) and v_r, v_z through
    sinc (finite on the axis too, to evaluate)."""
    import sympy
    R, Z = sympy.symbols("x y")
    pi = sympy.pi
    G = sympy.sin(pi * Z) + sympy.cos(pi * Z) / 2
    # 1 - cos(pi r) = 2 sin(pi r / 2)^2: no cancellation near the axis
    U = -2 * sympy.sin(pi * R / 2) ** 2 * sympy.diff(G, Z) / (pi ** 2 * R)
    W = sympy.sin(pi * R) * G / (pi * R)
    P = sympy.cos(pi * R) * Z
    J = 1 + (1 + sympy.cos(pi * R)) * (1 + Z ** 2) / 2
    omega = R * (sympy.cos(pi * R) * sympy.sin(pi * Z) + (1 + Z) / 2)
    on_axis = (-sympy.sin(pi * R / 2) * sympy.sinc(pi * R / 2) * sympy.diff(G, Z) / pi,
               sympy.sinc(pi * R) * G)
    return (R, Z), (U, W, P, J, omega), on_axis


@functools.lru_cache(maxsize=4)
def _fields(kappa: float, gamma: float, spin_hoop: bool):
    """The exact fields, the body force (f_r, f_z) and the couple m, numpy callables;
    ``spin_hoop=False`` derives m without gamma omega / r^2 (a wrong couple)."""
    import sympy
    (R, Z), (U, W, P, J, omega), (U_axis, W_axis) = cylindrical_fields()
    d = sympy.diff
    lap = lambda e: d(R * d(e, R), R) / R + d(e, Z, 2)
    t_rr, t_zz, t_rz = 2 * J * d(U, R), 2 * J * d(W, Z), J * (d(U, Z) + d(W, R))
    stress = (d(R * t_rr, R) / R + d(t_rz, Z) - 2 * J * U / R ** 2,
              d(R * t_rz, R) / R + d(t_zz, Z))
    vlap = (lap(U) - U / R ** 2, lap(W))
    rot = (d(omega, Z), -d(R * omega, R) / R)
    force = [d(P, x) - stress[i] - kappa * vlap[i] - kappa * rot[i]
             for i, x in enumerate((R, Z))]
    curl = d(W, R) - d(U, Z)
    spin_lap = lap(omega) - (omega / R ** 2 if spin_hoop else 0)
    couple = -gamma * spin_lap - kappa * (curl - 2 * omega)
    num = lambda e: sympy.lambdify((R, Z), e, "numpy")
    return ([num(e) for e in (U_axis, W_axis, P, J, omega)], [num(e) for e in force],
            num(couple))


def _mutate(model, mutation: str | None) -> None:
    """Assemble ``model``'s wrong form in place (see the module's docstring)."""
    if mutation is None:
        return
    if mutation not in MUTATIONS:
        raise ValueError(f"mutation={mutation!r}; known: {', '.join(MUTATIONS)}")
    ops, spin = model.disc.ops, model.balance("spin")
    r = np.asarray(model.grid.mesh.cellCenters[0])
    if mutation == "no-omega-over-r2":
        A = (spin.operator - sp.diags(spin.gamma * ops.volumes / r ** 2)).tocsr()
        spin.operator = A
        spin.diffusion = (A, spin.diffusion[1])
    elif mutation == "no-kappa-hoop":
        flow, right = model.flow, type(model.flow).hoop

        def hoop(self, state):
            return right(self, state) - self.spin.kappa * ops.volumes / r ** 2
        flow.hoop = types.MethodType(hoop, flow)
    else:                                        # rot omega's radial part as d omega/dr
        coupling = spin.coupling
        radial = coupling.v_grad[0]
        coupling.v_grad[0] = Affine((radial.M - sp.diags(ops.volumes * ops.area_moment[0]))
                                    .tocsr(), radial.c)


def axisymmetric_spin_model(n: int, *, kappa: float = KAPPA, gamma: float = GAMMA,
                            mutation: str | None = None, spin_hoop_couple: bool = True,
                            solver: str = "coupled"):
    """The model of the manufactured problem (n even: L n an integer) and the exact
    (v_r, v_z, p, J, omega) as functions of (r, z).  ``mutation``: a wrong model (see the
    module's docstring); ``spin_hoop_couple=False``: the couple m derived without the
    gamma omega / r^2 term (the right model, a wrong forcing)."""
    exact, force, m = _fields(float(kappa), float(gamma), bool(spin_hoop_couple))
    fu, fw, _, fJ, fo = exact
    model = closed_box_model(n, (fu, fw), force, fJ,
                             scene_changes=dict(geometry="axisymmetric", kappa=kappa,
                                                gamma=gamma, s=0.0, spin_walls="zero",
                                                solver=solver),
                             spin_source=on_cells(m), spin_wall_value=on_faces(fo))
    _mutate(model, mutation)
    return model, exact


def axisymmetric_spin_errors(n: int, **options) -> dict:
    """Relative L2 errors (at the cell centres) of velocity, the mean-free pressure and
    omega, the solve's reason, residuals and wall time, and what the model assembled
    (``options``: those of :func:`axisymmetric_spin_model`)."""
    model, (fu, fw, fp, _, fo) = axisymmetric_spin_model(n, **options)
    out = solved_errors(model, (fu, fw, fp), {"omega": fo})
    return {**out, "spin": model.balance("spin") is not None,
            "axisymmetric": bool(model.grid.axisymmetric),
            "hoop_factor": model.flow.hoop_factor()}
