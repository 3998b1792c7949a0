"""Microinertia balance (MODEL.md section 2, paper eq. 2.10).

    dJ/dt + v . grad J = chi(J, p)

as FiPy terms ``[TransientTerm] + UpwindConvectionTerm(F) + ImplicitSourceTerm(s)
== source``, with the face velocity from the Rhie-Chow fluxes F, J = J0 on the
inlet, free outflow on the outlet (``faceGrad`` constrained to 0) and no flux
through walls (F = 0 there).

Production laws (the part that decreases J is implicit, ``s >= 0``):

``compression-only`` (default): chi = -alpha max(p, 0) (J - 1); keeps 1 <= J <= J0.
``literal`` (paper eq. 1.10):   chi = -alpha p (J - 1); under tension (p < 0) J
grows, explicitly lagged.

A user law is a callable ``law(J, p) -> chi`` on numpy arrays; it is
linearised about the current J, with its decreasing part implicit.  It must
return finite values for finite J and p: a NaN or inf raises
:class:`ProductionLawError`, which names the law.

The J rows of the coupled Newton step carry the whole derivative d chi / dJ
(also its increasing part, which the linear J solve keeps explicit): Newton
then converges quadratically for the literal law and for user laws too.

``scheme="tvd"`` adds a van Leer limited deferred correction to the upwind
flux (second order where J is smooth, bounded at jumps).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import fipy

from .fvops import term_matrix
from .linsolve import DirectSolver

__all__ = ["MicroinertiaEquation", "PRODUCTION_LAWS", "CONVECTION_SCHEMES",
           "ProductionLawError", "J_BOUND_MARGIN", "bound_margin"]

PRODUCTION_LAWS = {
    "compression-only": "chi = -alpha max(p, 0) (J - 1)",
    "literal": "chi = -alpha p (J - 1) (paper eq. 1.10)",
}
CONVECTION_SCHEMES = ("upwind", "tvd")

#: J this far (absolute) beyond a bound counts as outside it: rounding of
#: J near J0 = 20 is about 4e-15, so 1e-9 separates overshoot from rounding
J_BOUND_MARGIN = 1e-9


def bound_margin(J0: float) -> float:
    """``J_BOUND_MARGIN``, or 64 roundings of J0 when that is larger (J0 > 7e4)."""
    return max(J_BOUND_MARGIN, 64 * float(np.finfo(float).eps) * J0)


class ProductionLawError(FloatingPointError):
    """A user production law returned NaN or inf for finite J and p."""

    def __init__(self, law_name: str, value: float, J: float, p: float):
        self.law_name = law_name
        super().__init__(
            f"production law {law_name!r} returned {value} at J={J:.6g}, p={p:.6g}; "
            "a law chi(J, p) must return finite values for every finite J and p")

    def stop(self, iteration: int, residuals: dict):
        """The named stop (``diverged-law``) of a solve that met this error."""
        from .convergence import SolverDivergedError
        return SolverDivergedError("diverged-law", iteration, residuals,
                                   f"fix the production law {self.law_name!r}: it must be "
                                   "finite wherever J and p are", str(self))


def _van_leer(r):
    return (r + np.abs(r)) / (1.0 + np.abs(r))


class MicroinertiaEquation:
    """The J equation on a flow discretisation's mesh and fluxes."""

    def __init__(self, disc, *, J0: float, alpha: float, law="compression-only",
                 scheme: str = "upwind"):
        if not callable(law) and law not in PRODUCTION_LAWS:
            raise ValueError(f"production law {law!r} is unknown; choose one of "
                             f"{', '.join(PRODUCTION_LAWS)} or pass a callable chi(J, p)")
        if scheme not in CONVECTION_SCHEMES:
            raise ValueError(f"convection scheme {scheme!r} must be one of {CONVECTION_SCHEMES}")
        self.disc = disc
        self.J0 = float(J0)
        self.alpha = float(alpha)
        self.law = law
        self.scheme = scheme
        mesh = disc.mesh
        self.var = fipy.CellVariable(mesh=mesh, name="J", value=self.J0, hasOld=True)
        inlet = fipy.FaceVariable(mesh=mesh, value=np.asarray(disc.grid.inlet)) > 0.5
        outlet = fipy.FaceVariable(mesh=mesh, value=np.asarray(disc.grid.outlet)) > 0.5
        self.var.constrain(self.J0, where=inlet)
        self.var.faceGrad.constrain(0.0, where=outlet)
        self.face_velocity = fipy.FaceVariable(mesh=mesh, rank=1, name="J face velocity")
        self.sink = fipy.CellVariable(mesh=mesh, name="implicit sink")
        self.source = fipy.CellVariable(mesh=mesh, name="source")
        self.solver = DirectSolver(permc_spec="COLAMD", diag_pivot_thresh=1.0)

    @property
    def name(self) -> str:
        return self.law if isinstance(self.law, str) else getattr(self.law, "__name__", "user")

    def describe(self, transient: bool) -> list[str]:
        lines = []
        if transient:
            lines.append("TransientTerm: dJ/dt")
        lines.append("UpwindConvectionTerm: v . grad J (Rhie-Chow fluxes)"
                     + (" + van Leer deferred correction" if self.scheme == "tvd" else ""))
        formula = PRODUCTION_LAWS.get(self.name, "user law chi(J, p)") if isinstance(self.law, str) \
            else "user law chi(J, p), linearised"
        lines.append(f"ImplicitSourceTerm + source: {formula}")
        return lines

    # -- production ---------------------------------------------------------
    def _user_chi(self, J: np.ndarray, p: np.ndarray) -> np.ndarray:
        """The user law at (J, p), checked: non-finite output for finite input raises."""
        chi = np.broadcast_to(np.asarray(self.law(J, p), dtype=float), np.shape(J))
        bad = ~np.isfinite(chi) & np.isfinite(J) & np.isfinite(p)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ProductionLawError(self.name, float(chi[i]), float(J[i]), float(p[i]))
        return chi

    def _linearised_production(self, J: np.ndarray, p: np.ndarray):
        """(s, c, g) with chi ~ -s J + c, s >= 0 (implicit) about the current J;
        g = max(d chi / dJ, 0) is the increasing part that ``c`` keeps explicit."""
        a = self.alpha
        if self.law == "compression-only":
            pp = np.maximum(p, 0.0)
            return a * pp, a * pp, np.zeros_like(J)
        if self.law == "literal":
            pp, pm = np.maximum(p, 0.0), np.maximum(-p, 0.0)
            return a * pp, a * pp + a * pm * (J - 1.0), a * pm
        chi = self._user_chi(J, p)
        eps = 1e-7 * np.maximum(np.abs(J), 1.0)
        slope = (self._user_chi(J + eps, p) - chi) / eps
        s = np.maximum(-slope, 0.0)
        return s, chi + s * J, np.maximum(slope, 0.0)

    # -- assembly -------------------------------------------------------------
    def _system(self, state, dt=None, J_old=None):
        """FiPy's matrix and right-hand side of the J equation at ``state``
        and the explicit growth rate g per cell (0 in cells held fixed)."""
        ops = self.disc.ops
        J = state.J if state.J is not None else np.full(ops.nc, self.J0)
        self.face_velocity.setValue(ops.normals * (state.flux / ops.areas))
        s, c, growth = self._linearised_production(J, state.p)
        self.sink.setValue(s)
        self.source.setValue(c + self._tvd_correction(J, state.flux))
        term = fipy.UpwindConvectionTerm(coeff=self.face_velocity) \
            + fipy.ImplicitSourceTerm(coeff=self.sink) - self.source
        if dt is not None:
            self.var.setValue(J_old if J_old is not None else J)
            self.var.updateOld()
            term = fipy.TransientTerm(coeff=1.0) + term
        A, b = term_matrix(term, self.var, dt=dt)
        A, b, idle = self._hold_undetermined(A, b, J)
        return A, b, np.where(idle, 0.0, growth)

    @staticmethod
    def _hold_undetermined(A, b, J):
        """Cells that nothing flows through and nothing grinds (zero diagonal:
        e.g. a medium at rest) have no equation for J: keep their J."""
        diag = A.diagonal()
        idle = diag <= 1e-14 * max(np.abs(diag).max(), 1e-300)
        if not idle.any():
            return A, b, idle
        keep = sp.diags((~idle).astype(float))
        A = (keep @ A + sp.diags(idle.astype(float))).tocsr()
        b = np.where(idle, J, b)
        return A, b, idle

    def _tvd_correction(self, J: np.ndarray, flux: np.ndarray) -> np.ndarray:
        """Per-volume source -(1/V) sum_f F_f (J_f^TVD - J_f^upwind) on interior faces."""
        if self.scheme == "upwind":
            return np.zeros_like(J)
        ops = self.disc.ops
        fi = ops._fi
        i0, i1 = ops.id0[fi], ops.id1[fi]
        F = flux[fi]
        up = np.where(F >= 0, i0, i1)
        down = np.where(F >= 0, i1, i0)
        # gradient of J with J0 on the inlet and the cell value elsewhere on the boundary
        Jf = ops.interpolate_cell_field(J)
        Jf = np.where(np.asarray(self.disc.grid.inlet), self.J0, Jf)
        grad = np.array([(ops.S @ (Jf * ops.areas * ops.normals[k])) / ops.volumes for k in (0, 1)])
        d = np.asarray(self.disc.mesh.cellCenters)[:, down] - np.asarray(self.disc.mesh.cellCenters)[:, up]
        jump = J[down] - J[up]
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(np.abs(jump) > 1e-300, 2.0 * (grad[:, up] * d).sum(0) / jump - 1.0, 0.0)
        face_tvd = 0.5 * _van_leer(r) * jump
        net = np.zeros_like(J)
        np.add.at(net, i0, F * face_tvd)
        np.add.at(net, i1, -F * face_tvd)
        return -net / ops.volumes

    def newton_blocks(self, state, dt=None, J_old=None):
        """Pieces of the J rows of a coupled Newton step.

        Returns ``(A, b, dR_dJ, J_up, dR_dp)``: FiPy's matrix and right-hand
        side (``R_J = A J - b``), d R_J / d J at fixed fluxes
        (``A - V diag(g)``, g the explicit growth rate), the upwind face value
        of J that multiplies each face flux (J0 on inflowing inlet faces) and
        d R_J / d p per cell.
        """
        A, b, growth = self._system(state, dt, J_old)
        ops = self.disc.ops
        J, p, F = state.J, state.p, state.flux
        id1 = np.where(ops.id1 >= 0, ops.id1, ops.id0)
        J_up = np.where(F >= 0, J[ops.id0], J[id1])
        inlet = np.asarray(self.disc.grid.inlet, dtype=bool)
        J_up = np.where(inlet & (F < 0), self.J0, J_up)
        J_up = np.where(ops.wall, 0.0, J_up)
        V = ops.volumes
        dR_dJ = (A - sp.diags(V * growth)).tocsr() if growth.any() else A
        if self.law == "compression-only":
            dR_dp = self.alpha * (p > 0) * (J - 1.0) * V
        elif self.law == "literal":
            dR_dp = self.alpha * (J - 1.0) * V
        else:
            eps = 1e-7 * np.maximum(np.abs(p), 1.0)
            dR_dp = -(self._user_chi(J, p + eps) - self._user_chi(J, p - eps)) / (2 * eps) * V
        return A, b, dR_dJ, J_up, dR_dp

    def solve(self, state, dt=None, J_old=None) -> np.ndarray:
        """New J for the given fluxes and pressure (one linear solve)."""
        A, b, _ = self._system(state, dt, J_old)
        return self.solver.solve(b, A)

    def residual(self, state, dt=None, J_old=None) -> float:
        """Scale-free residual of the J equation at ``state`` (as for the flow)."""
        A, b, _ = self._system(state, dt, J_old)
        J = state.J
        r = A @ J - b
        scale = abs(A) @ np.abs(J) + np.abs(b)
        return float(np.linalg.norm(r) / max(np.linalg.norm(scale), 1e-300))
