"""Coupled (monolithic) Newton solve of velocity and pressure.

One Newton step solves, for the correction (du, dw, dp),

    [ A + N_xu - T_xu    N_xw - T_xw     V Gx + N_xp ] [du]     [R_x]
    [ N_yu - T_yu        A + N_yw - T_yw V Gy + N_yp ] [dw] = - [R_y]
    [ S Fu               S Fw            S Fp        ] [dp]     [R_c]

where ``A`` is FiPy's momentum matrix (Picard part), ``N = S diag(v_upwind)
dF`` the derivative of the convective flux through the face fluxes (Newton
part, only with inertia), ``T`` the transpose viscous term (only for variable
eta) and ``F = Fu u + Fw w + Fp p + f0`` the Rhie-Chow face flux.  The
microinertia J (when ground) is updated after each flow step with the
current fluxes and pressure, and the viscosity with it (Picard coupling).
The converged fields are those of SIMPLE: the same residuals vanish.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from .convergence import Monitor, SolverDivergedError, Tolerances
from .flow import FlowState
from .linsolve import DirectSolver, LinearSolveError

__all__ = ["newton_flow_step", "solve_steady_coupled"]


def _upwind_face_values(ops, phi: np.ndarray, flux: np.ndarray) -> np.ndarray:
    """Upwind face value of a cell field as FiPy's upwind term uses it
    (cell value on open faces, zero weight on walls)."""
    id1 = np.where(ops.id1 >= 0, ops.id1, ops.id0)
    up = np.where(flux >= 0, phi[ops.id0], phi[id1])
    return np.where(ops.wall, 0.0, up)


def newton_flow_step(model, state: FlowState, *, dt=None, old=None,
                     solver: DirectSolver | None = None, timers: dict | None = None):
    """Residuals at ``state`` and the Newton correction of (u, w, p).

    Returns ``(residuals, correction, D_face)``; the correction is None when
    only residuals were asked for (``solver is None``).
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
    if solver is None:
        return residuals, None, D

    t0 = time.perf_counter()
    SFu, SFw, SFp = ops.S @ Fu, ops.S @ Fw, ops.S @ Fp
    Pxu = Pxw = Pxp = Pyu = Pyw = Pyp = None
    if disc.inertia:
        uf = _upwind_face_values(ops, state.u, state.flux)
        wf = _upwind_face_values(ops, state.w, state.flux)
        Su, Sw = ops.S @ sp.diags(uf), ops.S @ sp.diags(wf)
        Pxu, Pxw, Pxp = Su @ Fu, Su @ Fw, Su @ Fp
        Pyu, Pyw, Pyp = Sw @ Fu, Sw @ Fw, Sw @ Fp
    add = lambda a, b: a if b is None else (b if a is None else a + b)
    h = disc.grid.h
    blocks = [[add(Axu, Pxu), add(Axw, Pxw), add(Gx.M, Pxp)],
              [add(Ayu, Pyu), add(Ayw, Pyw), add(Gy.M, Pyp)],
              [SFu / h, SFw / h, SFp / h]]
    rhs_parts = [-rx, -ry, -rc / h]
    if disc.closed:
        # closed domain: zero-mean pressure via a Lagrange multiplier that
        # spreads any boundary-flux inconsistency uniformly over the cells
        col, row = disc.mean_pressure_border()
        blocks[0].append(None)
        blocks[1].append(None)
        blocks[2].append(col / h)
        blocks.append([None, None, row, None])
        rhs_parts.append(-np.atleast_1d(row @ state.p).ravel())
    jac = sp.bmat(blocks, format="csc")
    rhs = np.concatenate(rhs_parts)
    timers["jacobian"] = timers.get("jacobian", 0.0) + time.perf_counter() - t0
    delta = solver.solve(rhs, jac)
    nc = disc.nc
    return residuals, (delta[:nc], delta[nc:2 * nc], delta[2 * nc:3 * nc]), D


def solve_steady_coupled(model, state: FlowState | None = None, *,
                         tolerances: Tolerances = Tolerances(),
                         solver: DirectSolver | None = None, strict: bool = True,
                         progress=None):
    """Steady flow (and J) by Newton steps on (u, w, p) and J updates.

    Returns ``(state, info)``; ``info`` has the reason, iterations, final
    residuals, the time split and the linear-solver statistics.
    """
    disc = model.disc
    state = state if state is not None else model.initial_state()
    solver = solver or DirectSolver()
    tol = {"momentum": tolerances.momentum, "continuity": tolerances.continuity}
    if model.micro is not None:
        tol["microinertia"] = tolerances.microinertia
    monitor = Monitor(tolerances=tol, growth_limit=tolerances.growth_limit,
                      max_iterations=tolerances.max_iterations, label="coupled",
                      hint=("the Newton iteration diverged: try solver='simple' or a "
                            "pseudo-transient start (transient run), or check the parameters"),
                      progress=progress)
    timers = {}
    t_start = time.perf_counter()
    residuals = {}
    for iteration in range(tolerances.max_iterations + 1):
        try:
            (r_mom, r_cont), delta, D = newton_flow_step(
                model, state, solver=solver if iteration < tolerances.max_iterations else None,
                timers=timers)
        except LinearSolveError as exc:
            raise SolverDivergedError("diverged-linear-solve", iteration, residuals,
                                      "the Jacobian is singular: check the parameters "
                                      "for NaN/inf or a degenerate geometry",
                                      str(exc)) from exc
        residuals = {"momentum": r_mom, "continuity": r_cont}
        if model.micro is not None:
            residuals["microinertia"] = model.micro.residual(state)
        if monitor.check(iteration, residuals):
            break
        if delta is None:
            monitor.not_converged(iteration, residuals, strict)
            break
        du, dw, dp = delta
        state.u += du
        state.w += dw
        state.p += dp
        state.flux = disc.face_flux(state, D)
        if model.micro is not None:
            t0 = time.perf_counter()
            state.J = model.micro.solve(state)
            timers["microinertia"] = timers.get("microinertia", 0.0) + time.perf_counter() - t0
    wall = time.perf_counter() - t_start
    lin = solver.stats()
    info = {"solver": "coupled", "reason": monitor.reason, "converged": monitor.reason == "converged",
            "iterations": iteration, "residuals": residuals, "wall_time_s": wall,
            "time_assembly_s": timers.get("assembly", 0.0) + timers.get("jacobian", 0.0),
            "time_linear_s": lin["factor_time_s"] + lin["solve_time_s"],
            "time_microinertia_s": timers.get("microinertia", 0.0),
            **{f"linear_{k}": v for k, v in lin.items()}}
    info["time_other_s"] = wall - info["time_assembly_s"] - info["time_linear_s"] - info["time_microinertia_s"]
    return state, info
