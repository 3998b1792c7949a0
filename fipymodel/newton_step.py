"""One Newton step of the coupled solver: residuals and Jacobian at an iterate.

The step solves, for the correction (du, dw, dp),

    [ A + N_xu - T_xu    N_xw - T_xw     V Gx + N_xp ] [du]     [R_x]
    [ N_yu - T_yu        A + N_yw - T_yw V Gy + N_yp ] [dw] = - [R_y]
    [ S Fu               S Fw            S Fp        ] [dp]     [R_c]

where ``A`` is FiPy's momentum matrix (Picard part), ``N = S diag(v_upwind)
dF`` the derivative of the convective flux through the face fluxes (Newton
part, only with inertia), ``T`` the transpose viscous term (only for variable
eta) and ``F = Fu u + Fw w + Fp p + f0`` the Rhie-Chow face flux.  With J in
the system (``couple_J``) a fourth block row and column hold the J equation
(its whole derivative d chi / dJ included) and d(momentum)/dJ through eta(J).
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from .flow import FlowState
from .linsolve import DirectSolver, block_gauss_seidel_gmres

__all__ = ["NewtonSystem", "newton_flow_step"]


def _upwind_face_values(ops, phi: np.ndarray, flux: np.ndarray) -> np.ndarray:
    """Upwind face value of a cell field as FiPy's upwind term uses it
    (cell value on open faces, zero weight on walls)."""
    id1 = np.where(ops.id1 >= 0, ops.id1, ops.id0)
    up = np.where(flux >= 0, phi[ops.id0], phi[id1])
    return np.where(ops.wall, 0.0, up)


class NewtonSystem:
    """Residuals of one iterate and, on demand, its Newton correction."""

    def __init__(self, residuals, D, build, coupled_J=False):
        self.residuals = residuals
        self.D = D
        self._build = build
        self.coupled_J = coupled_J
        #: True when GMRES failed and the correction lacks its J part
        self.gmres_fallback = False

    def correction(self, solver: DirectSolver, timers: dict):
        """Solve the Newton system: (du, dw, dp[, dJ]).

        With J in the system, the flow block K is factorised alone and the
        whole system is solved by GMRES with the block Gauss-Seidel
        preconditioner ``[[K, 0], [C, A_J]]`` (one K solve and one cheap J
        solve per GMRES iteration): full-Newton convergence for the price of
        the flow factorisation.  If GMRES fails, the J part is dropped
        (``gmres_fallback`` is set) and the caller falls back to a Picard J
        update.
        """
        t0 = time.perf_counter()
        if self._build is None:
            raise RuntimeError("a NewtonSystem's correction is computed once")
        K, rhs, nc, coupling = self._build()
        self._build = None       # its matrices are not needed again: free them now
        timers["jacobian"] = timers.get("jacobian", 0.0) + time.perf_counter() - t0
        split = lambda x: tuple(x[k * nc:(k + 1) * nc] for k in range(3))
        if coupling is None:
            return split(solver.solve(rhs, K))
        B, C, AJ, rJ = coupling
        if solver.reuse and solver.has_factorization:
            # the last factorisation of K preconditions the new system
            result = block_gauss_seidel_gmres(solver, K, B, C, AJ, rhs, rJ)
            if result is not None:
                return split(result[0]) + (result[1],)
        solver.factorize(K)
        first = solver.solve(rhs)
        result = block_gauss_seidel_gmres(solver, K, B, C, AJ, rhs, rJ, first_flow=first)
        if result is None:
            self.gmres_fallback = True
            return split(first)
        return split(result[0]) + (result[1],)


def newton_flow_step(model, state: FlowState, *, dt=None, old=None, timers: dict | None = None,
                     couple_J: bool = False, compact: bool = False):
    """Assemble the flow equations at ``state``: a :class:`NewtonSystem`.

    With ``couple_J`` (and a J equation) the system also holds the J rows and
    the d(momentum)/dJ columns (through eta(J)), so one Newton step updates
    (u, w, p, J) together; the correction then has four parts.
    Updates ``state.flux`` to the Rhie-Chow fluxes of ``state``.
    """
    disc = model.disc
    ops = disc.ops
    timers = timers if timers is not None else {}
    t0 = time.perf_counter()
    eta_face = model.eta_face(state.J)
    mom = disc.momentum(state, eta_face, dt=dt, old=old)
    D = disc.face_D(mom.a_p)
    Fu, Fw, Fp, f0 = disc.flux_operator(D)
    state.flux = Fu @ state.u + Fw @ state.w + Fp @ state.p + f0
    Gx, Gy = disc.vgrad_p
    rx = mom.A @ state.u - mom.bx + Gx(state.p)
    ry = mom.A @ state.w - mom.by + Gy(state.p)
    Axu, Axw, Ayu, Ayw = mom.A, None, None, mom.A
    if model.transpose_term:
        ((Txu, Txw), (Tyu, Tyw)), (cx, cy) = disc.transpose_operator(eta_face)
        rx = rx - (Txu @ state.u + Txw @ state.w + cx)
        ry = ry - (Tyu @ state.u + Tyw @ state.w + cy)
        Axu, Axw, Ayu, Ayw = mom.A - Txu, -Txw, -Tyu, mom.A - Tyw
    rc = ops.S @ state.flux
    residuals = disc.relative_residuals(state, mom, eta_face, model.transpose_term)
    timers["assembly"] = timers.get("assembly", 0.0) + time.perf_counter() - t0
    u, w, flux = state.u.copy(), state.w.copy(), state.flux.copy()
    p = state.p.copy()
    coupled_J = couple_J and model.micro is not None
    if coupled_J:
        t0 = time.perf_counter()
        AJ, bJ, dRJ_dJ, J_up, dRJ_dp = model.micro.newton_blocks(
            state, dt=dt, J_old=None if old is None else old.J)
        rJ = AJ @ state.J - bJ
        scale = abs(AJ) @ np.abs(state.J) + np.abs(bJ)
        residuals = residuals + (float(np.linalg.norm(rJ) / max(np.linalg.norm(scale), 1e-300)),)
        # d R / d J through eta(J): -S diag(A_f * stress_f) d eta_f / d J
        deta = sp.diags(model.law.derivative(state.J))
        interp = ops.average + sp.diags((~ops.interior).astype(float)) @ ops.first
        stress = [disc.v_normal_grad[0](u), disc.v_normal_grad[1](w)]
        if model.transpose_term:
            fg = disc.face_gradients()
            for i in (0, 1):
                stress[i] = stress[i] + ops.normals[0] * fg[0][i](u) + ops.normals[1] * fg[1][i](w)
        dRx_dJ = -(ops.S @ sp.diags(ops.areas * stress[0]) @ interp @ deta)
        dRy_dJ = -(ops.S @ sp.diags(ops.areas * stress[1]) @ interp @ deta)
        timers["microinertia"] = timers.get("microinertia", 0.0) + time.perf_counter() - t0

    def build():
        Fp_jac = Fp
        if compact:
            # Jacobian of the Rhie-Chow flux without the averaged cell-gradient
            # part: a 5-point pressure stencil, far less LU fill; the residual
            # keeps the full flux, so the converged answer is unchanged.
            Fp_jac = (sp.diags(D * ops.areas) @ (-disc.p_normal_grad.M)).tocsr()
        SFu, SFw, SFp = ops.S @ Fu, ops.S @ Fw, ops.S @ Fp_jac
        Pxu = Pxw = Pxp = Pyu = Pyw = Pyp = None
        if disc.inertia:
            Su = ops.S @ sp.diags(_upwind_face_values(ops, u, flux))
            Sw = ops.S @ sp.diags(_upwind_face_values(ops, w, flux))
            Pxu, Pxw, Pxp = Su @ Fu, Su @ Fw, Su @ Fp_jac
            Pyu, Pyw, Pyp = Sw @ Fu, Sw @ Fw, Sw @ Fp_jac
        add = lambda a, b: a if b is None else (b if a is None else a + b)
        h = disc.grid.h
        blocks = [[add(Axu, Pxu), add(Axw, Pxw), add(Gx.M, Pxp)],
                  [add(Ayu, Pyu), add(Ayw, Pyw), add(Gy.M, Pyp)],
                  [SFu / h, SFw / h, SFp / h]]
        rhs_parts = [-rx, -ry, -rc / h]
        coupling = None
        if coupled_J:
            SJ = ops.S @ sp.diags(J_up)
            B = sp.bmat([[dRx_dJ], [dRy_dJ], [sp.csr_matrix((disc.nc, disc.nc))]], format="csr")
            C = sp.bmat([[SJ @ Fu / h, SJ @ Fw / h, (SJ @ Fp_jac + sp.diags(dRJ_dp)) / h]],
                        format="csr")
            coupling = (B, C, (dRJ_dJ / h).tocsr(), -rJ / h)
        if disc.closed:
            assert not coupled_J, 'a closed domain has no J inflow'
            # closed domain: zero-mean pressure via a Lagrange multiplier that
            # spreads any boundary-flux inconsistency uniformly over the cells
            col, row = disc.mean_pressure_border()
            blocks[0].append(None)
            blocks[1].append(None)
            blocks[2].append(col / h)
            blocks.append([None, None, row, None])
            rhs_parts.append(-np.atleast_1d(row @ p).ravel())
        return sp.bmat(blocks, format="csr"), np.concatenate(rhs_parts), disc.nc, coupling

    return NewtonSystem(residuals, D, build, coupled_J)
