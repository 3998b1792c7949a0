"""Microinertia balance (docs/model.md section 2, paper eq. 2.10).

    dJ/dt + v . grad J = chi(J, p)

a transported scalar (``scalar_transport.py``: FiPy's ``UpwindConvectionTerm``
on the Rhie-Chow fluxes, the transient term, the residual and the Newton
blocks) whose source is the production law linearised about the current J,
``chi ~ -s J + c`` with s >= 0 implicit and the increasing part g explicit
(``laws/production.py``); J = J0 on the inlet, free outflow on the outlet
(``faceGrad`` constrained to 0) and no flux through walls (F = 0 there).  The
Newton rows hold the whole d chi/dJ (quadratic convergence for every law)
and ``d R_J / d p = -V d chi / dp``.

``scheme="tvd"`` adds a van Leer limited deferred correction to the upwind
flux (second order where J is smooth, bounded at jumps).
"""

from __future__ import annotations

import math

import numpy as np
import fipy

from fipymodel.balances.base import State, Unknown
from fipymodel.balances.scalar_transport import ScalarTransportBalance, SourceRates
from fipymodel.laws.production import ProductionLaw
from fipymodel.parameter_tables.balances import MICROINERTIA_PARAMETERS, SCHEME, SCHEMES

__all__ = ["MicroinertiaBalance", "J_BOUND_MARGIN", "SCHEME", "SCHEMES", "bound_margin"]

#: J this far (absolute) beyond a bound counts as outside it: rounding of
#: J near J0 = 20 is about 4e-15, so 1e-9 separates overshoot from rounding
J_BOUND_MARGIN = 1e-9


def bound_margin(J0: float) -> float:
    """``J_BOUND_MARGIN``, or 64 roundings of J0 when that is larger (J0 > 7e4)."""
    return max(J_BOUND_MARGIN, 64 * float(np.finfo(float).eps) * J0)




class MicroinertiaBalance(ScalarTransportBalance):
    """The J equation on the flow discretisation's mesh and fluxes."""

    name = "microinertia"
    residual_names = ("microinertia",)
    parameters = MICROINERTIA_PARAMETERS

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
        var = fipy.CellVariable(mesh=mesh, name="J", value=self.J0)
        inlet = np.asarray(disc.grid.inlet, dtype=bool)
        var.constrain(self.J0, where=fipy.FaceVariable(mesh=mesh, value=inlet) > 0.5)
        var.faceGrad.constrain(
            0.0, where=fipy.FaceVariable(mesh=mesh, value=np.asarray(disc.grid.outlet)) > 0.5)
        self.setup_transport(var, field="J", inflow=np.where(inlet, self.J0, np.nan))

    @property
    def unknowns(self) -> tuple[Unknown, ...]:
        return (Unknown("J", "microinertia", "1", self.bounds, bound_margin(self.J0),
                        expected=(1.0, self.J0), expected_label=f"[1, J0={self.J0:g}]"),)

    def initial_fields(self, kind: str) -> dict[str, np.ndarray]:
        return {"J": np.full(self.disc.nc, 0.0 if kind == "empty" else self.J0)}

    # -- words -------------------------------------------------------------------
    def terms(self, transient: bool) -> dict[str, list[str]]:
        mass = getattr(self.disc, "medium", None) is not None
        lines = ([("storage d(rho J)/dt: V (rho J - rho_old J_old) / dt" if mass else
                   "TransientTerm: dJ/dt")] if transient else [])
        lines.append("UpwindConvectionTerm: v . grad J (Rhie-Chow fluxes)"
                     + (" + van Leer deferred correction" if self.scheme == "tvd" else ""))
        lines.append(f"ImplicitSourceTerm + source: {self.law.formula}")
        return {"microinertia": lines}

    def boundary_conditions(self) -> list[str]:
        return [f"inlet: J = J0 = {self.J0:g}", "outlet: free outflow of J",
                "walls: no flux of J"]

    def diagnostics(self, state: State) -> dict[str, float]:
        """Min and max J, J*, and the fraction of cells with J outside [J*, J0] by more
        than :func:`bound_margin`; J* = 1, or 0 in a transient from the empty crusher
        (J = 0 where no grain has arrived yet).  Counted from the returned J, which the
        solver judged unprojected (see ``solvers/newton.py``)."""
        J, margin = state["J"], bound_margin(self.J0)
        outside = (J < self.lower_bound - margin) | (J > self.J0 + margin)
        return {"min_J": float(np.min(J)), "max_J": float(np.max(J)),
                "J_lower_bound": self.lower_bound, "fraction_J_outside": float(np.mean(outside))}

    # -- the source ----------------------------------------------------------------
    #: J per unit mass: rho chi in a compressible medium
    per_unit_mass = True

    def source_rates(self, state: State) -> SourceRates:
        """chi linearised about J (``laws/production.py``) and d chi/dp."""
        J, p = state["J"], state["p"]
        s, c, growth = self.law.linearised(J, p)
        return SourceRates(s, c, growth, {"p": self.law.dchi_dp(J, p)})
