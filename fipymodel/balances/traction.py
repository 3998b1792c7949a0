"""Tractions on the boundary faces, with the face values the discretisation uses.

The force per unit area that the outside exerts on the medium through a
boundary face with outward normal n (docs/model.md sections 2 and 9):

    t = -p n + eta (grad v + grad v^T) n + kappa dv/dn + kappa omega (n_y, -n_x)

with the face pressure of the momentum equation's Gauss gradient (the
prescribed value on open faces, the linear extrapolation ``1.5 p_P - 0.5 p_Q``
on walls), the face gradients of ``FlowDiscretization.face_gradients`` (the
one-sided ``(v_b - v_P)/d`` along the normal on walls, zero normal gradient
on open faces) and omega's face value of its boundary condition.  Summed over
the faces these are the boundary terms of the discrete momentum balance, so
the total force on the walls is the one the solver's answer holds in
equilibrium (with ``symmetric=False`` for a constant-eta scene, whose momentum
equation has only ``div(eta grad v)``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fipymodel.balances.base import State

__all__ = ["Traction", "traction"]


@dataclass(frozen=True)
class Traction:
    """Per face (every face of the mesh; use the boundary ones): the face
    pressure and the viscous and spin parts of t, each ``(2, nfaces)``."""

    pressure: np.ndarray
    viscous: np.ndarray
    spin: np.ndarray
    normals: np.ndarray

    @property
    def total(self) -> np.ndarray:
        """``t = -p n + viscous + spin``, (2, nfaces)."""
        return -self.pressure * self.normals + self.viscous + self.spin


def viscous_traction(disc, eta_face: np.ndarray, state: State, symmetric: bool) -> np.ndarray:
    """``eta (grad v [+ grad v^T]) n`` per face, (2, nfaces)."""
    n = disc.ops.normals
    grad = [[disc.face_gradients()[k][a](state[c]) for a in (0, 1)]
            for k, c in enumerate(("vx", "vy"))]
    return np.array([eta_face * sum((grad[i][j] + (grad[j][i] if symmetric else 0.0)) * n[j]
                                    for j in (0, 1)) for i in (0, 1)])


def spin_traction(disc, coupling, state: State) -> np.ndarray:
    """``kappa dv/dn + kappa omega_f (n_y, -n_x)`` per face, (2, nfaces); zero without spin."""
    if coupling is None:
        return np.zeros((2, disc.ops.nf))
    ops, n = disc.ops, disc.ops.normals
    omega = state["omega"]
    omega_f = np.where(coupling.zero_gradient, omega[ops.id0], coupling.wall_omega(state))
    dv_dn = [disc.v_normal_grad[k](state[c]) for k, c in enumerate(("vx", "vy"))]
    return coupling.kappa * np.array([dv_dn[0] + omega_f * n[1], dv_dn[1] - omega_f * n[0]])


def traction(flow, state: State, symmetric: bool | None = None) -> Traction:
    """The traction parts of ``flow`` (a ``FlowBalance``) at ``state``.

    ``symmetric``: include ``eta grad v^T n``; default: as the momentum
    equation does (only when eta varies).
    """
    disc = flow.disc
    if symmetric is None:
        symmetric = flow.transpose_term
    return Traction(pressure=disc.p_face(state["p"]),
                    viscous=viscous_traction(disc, flow.eta_face(state), state, symmetric),
                    spin=spin_traction(disc, flow.spin, state), normals=disc.ops.normals)
