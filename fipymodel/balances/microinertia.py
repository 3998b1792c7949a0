"""Microinertia balance (docs/model.md section 2, paper eq. 2.10).

    dJ/dt + v . grad J = chi(J, p)

as FiPy terms ``[TransientTerm] + UpwindConvectionTerm(F) + ImplicitSourceTerm(s)
== source`` with the production law linearised about the current J,
``chi ~ -s J + c`` (``laws/production.py``), the face velocity from the
Rhie-Chow fluxes F, J = J0 on the inlet, free outflow on the outlet
(``faceGrad`` constrained to 0) and no flux through walls (F = 0 there).

Newton rows (scaled by 1/h like continuity): ``d R_J / d J = A - V diag(g)``
(the whole d chi / dJ, also the increasing part g that the linear J solve
keeps explicit: quadratic convergence for every law), ``d R_J / d F = S
diag(J_upwind)`` and ``d R_J / d p = -V d chi / dp``.

``scheme="tvd"`` adds a van Leer limited deferred correction to the upwind
flux (second order where J is smooth, bounded at jumps).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
import fipy

from fipymodel.balances.base import (FLUX, Balance, Linearization, Rows, State, StepContext,
                                     Unknown, hold_undetermined, scale_free_norm)
from fipymodel.fv.operators import term_matrix, tvd_correction
from fipymodel.laws.production import PRODUCTION_LAWS, ProductionLaw
from fipymodel.parameter import choice, number, used_by

__all__ = ["MicroinertiaBalance", "J_BOUND_MARGIN", "SCHEME", "SCHEMES", "bound_margin"]

#: J this far (absolute) beyond a bound counts as outside it: rounding of
#: J near J0 = 20 is about 4e-15, so 1e-9 separates overshoot from rounding
J_BOUND_MARGIN = 1e-9


def bound_margin(J0: float) -> float:
    """``J_BOUND_MARGIN``, or 64 roundings of J0 when that is larger (J0 > 7e4)."""
    return max(J_BOUND_MARGIN, 64 * float(np.finfo(float).eps) * J0)


#: convection schemes of the J equation (``scheme``)
SCHEMES = ("upwind", "tvd")
#: the scheme parameter, which the balance checks its ``scheme`` with
SCHEME = choice("scheme", SCHEMES, "upwind", "convection scheme of the J equation",
                used_by="microinertia")


class MicroinertiaBalance(Balance):
    """The J equation on the flow discretisation's mesh and fluxes."""

    name = "microinertia"
    residual_names = ("microinertia",)
    #: the J equation's parameters (docs/model.md section 2)
    parameters = used_by(
        "microinertia",
        choice("grinding", tuple(PRODUCTION_LAWS) + ("none",), "compression-only",
               "production law chi of J ('none': no J equation): a built-in name or an "
               "expression in J, p and the parameters", callable_ok=True, expression_ok=True),
        number("alpha", float, 1.575, 0.0, 1e8, "grinding rate in chi = -alpha p (J - 1)"),
        number("J0", float, 20.0, 1.0, 1e8, "microinertia of the inflowing grains (J* = 1)"),
        SCHEME)

    def __init__(self, disc, *, J0: float, law: ProductionLaw, scheme: str = SCHEME.default,
                 lower_bound: float = 1.0):
        """``lower_bound``: J* = 1, or 0 for a transient from the empty crusher."""
        self.bind(disc)
        self.J0 = float(J0)
        self.law = law
        self.scheme = SCHEME.check(scheme)
        # bounds the discrete J of a built-in law keeps (the Newton driver
        # projects iterates onto them): >= min(1, initial J), and <= J0 for
        # compression-only grinding (the literal law grows J under tension);
        # nothing is known of a user law's J, and the TVD deferred correction
        # is not bounded in 2-D (channel, n = 80: J down to 1 - 5e-6), so
        # neither is projected at all
        self.lower_bound = float(lower_bound)
        high = self.J0 if law.keeps_J_below_inflow else math.inf
        unbounded = law.user or scheme == "tvd"
        self.bounds = (-math.inf, math.inf) if unbounded else (self.lower_bound, high)
        mesh = disc.mesh
        self.var = fipy.CellVariable(mesh=mesh, name="J", value=self.J0, hasOld=True)
        inlet = np.asarray(disc.grid.inlet, dtype=bool)
        self.var.constrain(self.J0, where=fipy.FaceVariable(mesh=mesh, value=inlet) > 0.5)
        self.var.faceGrad.constrain(
            0.0, where=fipy.FaceVariable(mesh=mesh, value=np.asarray(disc.grid.outlet)) > 0.5)
        self.inflow = np.where(inlet, self.J0, np.nan)
        self.face_velocity = fipy.FaceVariable(mesh=mesh, rank=1, name="J face velocity")
        self.sink = fipy.CellVariable(mesh=mesh, name="implicit sink")
        self.source = fipy.CellVariable(mesh=mesh, name="source")

    @property
    def unknowns(self) -> tuple[Unknown, ...]:
        return (Unknown("J", "microinertia", "1", self.bounds, bound_margin(self.J0),
                        expected=(1.0, self.J0), expected_label=f"[1, J0={self.J0:g}]"),)

    def initial_fields(self, kind: str) -> dict[str, np.ndarray]:
        return {"J": np.full(self.disc.nc, 0.0 if kind == "empty" else self.J0)}

    # -- words -------------------------------------------------------------------
    def terms(self, transient: bool) -> dict[str, list[str]]:
        lines = ["TransientTerm: dJ/dt"] if transient else []
        lines.append("UpwindConvectionTerm: v . grad J (Rhie-Chow fluxes)"
                     + (" + van Leer deferred correction" if self.scheme == "tvd" else ""))
        lines.append(f"ImplicitSourceTerm + source: {self.law.formula}")
        return {"microinertia": lines}

    def boundary_conditions(self) -> list[str]:
        return [f"inlet: J = J0 = {self.J0:g}", "outlet: free outflow of J",
                "walls: no flux of J"]

    # -- assembly -------------------------------------------------------------
    def _system(self, state: State, ctx: StepContext):
        """FiPy's matrix and right-hand side of the J equation at ``state``
        and the explicit growth rate g per cell (0 in cells held fixed)."""
        ops = self.disc.ops
        J = state["J"]
        self.face_velocity.setValue(ops.normals * (state.flux / ops.areas))
        s, c, growth = self.law.linearised(J, state["p"])
        self.sink.setValue(s)
        self.source.setValue(c + self._tvd_correction(J, state.flux))
        term = fipy.UpwindConvectionTerm(coeff=self.face_velocity) \
            + fipy.ImplicitSourceTerm(coeff=self.sink) - self.source
        if ctx.transient:
            self.var.setValue(ctx.old["J"] if ctx.old is not None else J)
            self.var.updateOld()
            term = fipy.TransientTerm(coeff=1.0) + term
        A, b = term_matrix(term, self.var, dt=ctx.dt)
        # cells that nothing flows through and nothing grinds keep their J
        A, b, idle = hold_undetermined(A, b, J)
        return A, b, np.where(idle, 0.0, growth)

    def _tvd_correction(self, J: np.ndarray, flux: np.ndarray) -> np.ndarray:
        """Per-volume van Leer deferred correction (``fv.operators.tvd_correction``)."""
        if self.scheme == "upwind":
            return np.zeros_like(J)
        return tvd_correction(self.disc.ops, np.asarray(self.disc.mesh.cellCenters), J, flux,
                              self.inflow)

    # -- the balance -----------------------------------------------------------
    def linearize(self, state: State, ctx: StepContext) -> Linearization:
        A, b, growth = self._system(state, ctx)
        J = state["J"]
        r = A @ J - b
        residuals = {"microinertia": scale_free_norm(r, abs(A) @ np.abs(J) + np.abs(b))}
        frozen = State({"J": J.copy(), "p": state["p"].copy()}, state.flux.copy())

        def rows(columns) -> Rows:
            ops = self.disc.ops
            h = self.disc.grid.h
            V = ops.volumes
            dR_dJ = (A - sp.diags(V * growth)).tocsr() if growth.any() else A
            J_up = ops.upwind_face_values(frozen["J"], frozen.flux, self.inflow)
            dR_dp = -self.law.dchi_dp(frozen["J"], frozen["p"]) * V
            return Rows({"J": -r / h},
                        {("J", "J"): (dR_dJ / h).tocsr(), ("J", FLUX): ops.S @ sp.diags(J_up / h),
                         ("J", "p"): sp.diags(dR_dp / h)})
        return Linearization(residuals, rows)

    def residuals(self, state: State, ctx: StepContext) -> dict[str, float]:
        return self.linearize(state, ctx).residuals

    def segregated_system(self, state: State, ctx: StepContext) -> dict[str, tuple]:
        """The linear system ``A J = b`` for the given fluxes and pressure."""
        A, b, _ = self._system(state, ctx)
        return {"J": (A, b)}
