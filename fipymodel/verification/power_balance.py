"""The steady power balance of the medium (docs/model.md section 10): a check of
the discrete dissipation against the power put in.

Dotting the steady momentum balance with v and the spin balance with omega
and integrating over the medium (div v = 0, v . grad J = chi):

    int Phi dV = int f . v dV                          gravity, f = -g e_y
               + oint t . v dA                         tractions
               - oint 1/2 |v|^2 v . n dA               kinetic energy outflow (inertia)
               + oint gamma omega d omega/dn dA        couple stress
               - oint 1/2 s J omega^2 v . n dA         spin kinetic energy outflow (s > 0)
               + int 1/2 s omega^2 chi dV              ground spin inertia (s > 0)

    t = -p n + eta (grad v + grad v^T) n + kappa dv/dn + kappa omega (n_y, -n_x)

with Phi of ``balances/dissipation.py``.  The boundary integrals are sums over
the exterior faces with the values the discretisation uses there: velocity
the cell value on open faces (zero normal gradient), pressure the prescribed
one, the face gradients of ``FlowDiscretization.face_gradients``, omega's
face values of its boundary conditions, and the Rhie-Chow fluxes
``state.flux`` for v . n A.  Walls are at rest, so only the couple stress of
half-vorticity walls acts there.

An open face's values ``p = p_open, dv/dn = 0`` act on the momentum only
through the face flux they make, and what that flux fixes depends on the form
of the viscous term (the open boundary's "do-nothing" condition).  With the
transposed term (variable eta) it is the symmetric traction itself,
``t = -p_open n + eta (dv_n/dt) t_hat + kappa omega (n_y, -n_x)``, and the sums
above use the face values as they stand.  The Laplacian form
``div(eta grad v)`` of a constant-eta scene fixes ``eta dv/dn - p n = -p_open n``
instead, which leaves the normal viscous stress ``eta dv_n/dn = -eta dv_t/dt``
(continuity) of the symmetric traction in the medium:
:attr:`PowerBalance.normal_viscous`.

The discrete terms do not balance exactly: the imbalance is a
discretisation error (upwind convection dissipates what Phi does not count,
Gauss gradients by the stair-stepped walls) and falls as the grid is refined.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from fipymodel.balances.base import State
from fipymodel.balances.dissipation import Dissipation
from fipymodel.balances.traction import spin_traction, viscous_traction

__all__ = ["PowerBalance", "power_balance"]


@dataclass(frozen=True)
class PowerBalance:
    """The terms of the steady power balance (non-dimensional powers).

    ``dataclasses.replace(balance, gravity=0.0).relative_imbalance`` is the
    imbalance with a term left out.
    """

    #: int Phi dV
    dissipation: float
    #: int f . v dV, f = -g e_y (and a manufactured body force)
    gravity: float
    #: oint -p v . n dA (p prescribed on the open faces)
    pressure: float
    #: oint eta (grad v + grad v^T) n . v dA with the face values (dv/dn = 0 on open faces)
    viscous: float
    #: oint 1/2 |v|^2 v . n dA (0 in a Stokes scene)
    kinetic_outflow: float
    #: oint eta v_n dv_n/dn dA, dv_n/dn = -dv_t/dt, on the open faces of a
    #: Laplacian-form scene (constant eta, no transposed term); 0 otherwise
    normal_viscous: float = 0.0
    #: oint (kappa dv/dn + kappa omega (n_y, -n_x)) . v dA
    spin_traction: float = 0.0
    #: oint gamma omega d omega/dn dA
    couple_stress: float = 0.0
    #: oint 1/2 s J omega^2 v . n dA
    spin_kinetic_outflow: float = 0.0
    #: int 1/2 s omega^2 chi dV
    spin_production: float = 0.0

    @property
    def supplied(self) -> float:
        """The power put in: the right-hand side of the balance."""
        return (self.gravity + self.pressure + self.viscous + self.normal_viscous
                + self.spin_traction + self.couple_stress + self.spin_production
                - self.kinetic_outflow - self.spin_kinetic_outflow)

    @property
    def imbalance(self) -> float:
        """``supplied - dissipation``."""
        return self.supplied - self.dissipation

    @property
    def relative_imbalance(self) -> float:
        """``|supplied - dissipation| / dissipation``."""
        return abs(self.imbalance) / self.dissipation

    def as_dict(self) -> dict[str, float]:
        """The terms, the imbalance and the relative imbalance by name."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out.update(imbalance=self.imbalance, relative_imbalance=self.relative_imbalance)
        return out


def _dissipation_integral(model, state: State) -> float:
    """int Phi dV: the energy balance's Phi, or Phi of the flow (and spin) alone."""
    energy, spin = model.balance("energy"), model.balance("spin")
    if energy is not None:
        dissipation = energy.dissipation
    else:
        dissipation = Dissipation(model.disc, model.flow.spin,
                                  spin.gamma if spin is not None else 0.0)
    phi = dissipation.value(state, model.eta_cell(state))
    return float(np.sum(phi * model.disc.ops.volumes))


def _normal_viscous(ops, eta_face, v_face, grad) -> np.ndarray:
    """``eta v_n dv_n/dn`` per open face with ``dv_n/dn = -dv_t/dt`` (continuity;
    the tangential derivative is the adjacent cell's Gauss gradient)."""
    normal_y = ops.normals[1] ** 2 > 0.5
    v_n = ops.normals[0] * v_face[0] + ops.normals[1] * v_face[1]
    dvt_dt = np.where(normal_y, grad[0][0], grad[1][1])
    return np.where(ops.open, -eta_face * v_n * dvt_dt, 0.0)


def _spin_terms(model, state: State, v_face) -> dict[str, float]:
    """The spin balance's boundary and volume powers (per face, summed)."""
    disc, ops = model.disc, model.disc.ops
    spin, coupling = model.balance("spin"), model.flow.spin
    F, on = state.flux, ~ops.interior
    omega = state["omega"]
    # omega on the boundary: the cell value where its normal gradient is
    # zero, the wall value on walls, 0 on a zero inlet
    omega_f = np.where(coupling.zero_gradient, omega[ops.id0], coupling.wall_omega(state))
    d_omega_dn = np.where(coupling.zero_gradient, 0.0, (omega_f - omega[ops.id0]) / ops.dist)
    t = spin_traction(disc, coupling, state)
    power = t[0] * v_face[0] + t[1] * v_face[1]
    out = {"spin_traction": float(np.sum((ops.areas * power)[on])),
           "couple_stress": float(np.sum((ops.areas * spin.gamma * omega_f * d_omega_dn)[on]))}
    if spin.s:
        grinding = model.balance("microinertia")
        J = state.get("J", np.full(disc.nc, spin.J0))
        J_f = (ops.upwind_face_values(J, F, grinding.inflow) if grinding is not None
               else np.full(ops.nf, spin.J0))
        out["spin_kinetic_outflow"] = float(np.sum((0.5 * spin.s * J_f * omega_f ** 2 * F)[on]))
        if grinding is not None:
            chi = grinding.law(J, state["p"])
            out["spin_production"] = float(np.sum(0.5 * spin.s * omega ** 2 * chi * ops.volumes))
    return out


def power_balance(model, state: State) -> PowerBalance:
    """The terms of the steady power balance of ``model`` at its steady ``state``.

    Parameters
    ----------
    model : a :class:`fipymodel.Model` whose walls are at rest.
    state : its steady state (``fipymodel.solve_steady(model)[0]``), with the
        Rhie-Chow fluxes ``state.flux``.
    """
    disc, ops = model.disc, model.disc.ops
    if np.any(disc.wall_velocity):
        raise ValueError("the power balance is written for walls at rest; this model has "
                         "moving walls (wall_velocity != 0)")
    on = ~ops.interior
    v = [state["vx"], state["vy"]]
    v_face = [disc.v_face[k](v[k]) for k in (0, 1)]
    eta_face = model.flow.eta_face(state)
    grad = [[disc.face_gradients()[k][a](v[k]) for a in (0, 1)] for k in (0, 1)]
    t = viscous_traction(disc, eta_face, state, symmetric=True)
    viscous = t[0] * v_face[0] + t[1] * v_face[1]
    force = disc.body_force.copy()
    force[1] -= disc.g
    F = state.flux
    terms = {
        "dissipation": _dissipation_integral(model, state),
        "gravity": float(np.sum(ops.volumes * (force[0] * v[0] + force[1] * v[1]))),
        "pressure": float(np.sum((-disc.p_face(state["p"]) * F)[on])),
        "viscous": float(np.sum((ops.areas * viscous)[on])),
        "kinetic_outflow": (float(np.sum((0.5 * (v_face[0] ** 2 + v_face[1] ** 2) * F)[on]))
                            if disc.inertia else 0.0),
    }
    if not model.flow.transpose_term:
        terms["normal_viscous"] = float(np.sum(
            ops.areas * _normal_viscous(ops, eta_face, v_face, grad)))
    if model.balance("spin") is not None:
        terms.update(_spin_terms(model, state, v_face))
    return PowerBalance(**terms)
