"""SIMPLE / SIMPLEC pressure-velocity coupling (segregated steady solver).

One sweep, with under-relaxation alpha_u of the momentum and alpha_p of the
pressure:

1. momentum predictor: ``(A + (1 - alpha_u)/alpha_u a_P) v* = b - V grad p + T(v)
   + (1 - alpha_u)/alpha_u a_P v`` for both components with one factorisation
   (the transpose viscous term T is lagged);
2. Rhie-Chow fluxes F* of (v*, p) with the unrelaxed D = V / a_P;
3. pressure correction, a FiPy ``DiffusionTerm(coeff=Dc_f)`` for p' with
   p' = 0 on open faces: ``div(Dc grad p') = sum_f F*``; ``Dc = alpha_u V / a_P``
   (SIMPLE) or ``V / (a_P / alpha_u - sum a_nb)`` (SIMPLEC);
4. corrections ``v = v* - Dc grad p'``, ``p += alpha_p p'``, ``F = F* - Dc_f A_f dp'/dn``.

The relaxation only shapes the path: the converged fields make the same
unrelaxed residuals vanish as the coupled solver (see ``coupled.py``).
Matrices and factorisations are reused while their coefficients are frozen
(constant viscosity without inertia).
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
import fipy

from .convergence import Monitor, SolverDivergedError, Tolerances
from .flow import FlowState
from .fvops import term_matrix
from .linsolve import DirectSolver, LinearSolveError

__all__ = ["solve_steady_simple", "pressure_correction_term"]

#: sweeps within which a SIMPLE(C) residual not yet at round-off halves: the
#: paper and funnel scenes at n = 20 (SIMPLEC, 0.9) lose a factor 0.64 per 4
#: sweeps near 1e-14, so 50 sweeps (a factor 3e-3) without halving is stagnation
SWEEPS_PER_HALVING = 50


def pressure_correction_term(D_face_var):
    """The pressure-correction operator ``div(Dc grad p')`` as a FiPy term."""
    return fipy.DiffusionTerm(coeff=D_face_var)


def _check_relaxation(name, value, allow_one=True):
    upper_ok = value <= 1 if allow_one else value < 1
    if not (isinstance(value, (int, float)) and 0 < value and upper_ok):
        raise ValueError(f"{name}={value!r} must lie in (0, 1{']' if allow_one else ')'}")


def solve_steady_simple(model, state: FlowState | None = None, *,
                        tolerances: Tolerances = Tolerances(max_iterations=20000),
                        relax_velocity: float = 0.9, relax_pressure: float = 0.2,
                        variant: str = "simplec", strict: bool = True, progress=None):
    """Steady flow (and J) by SIMPLE or SIMPLEC sweeps.

    ``variant="simplec"`` (default) uses the SIMPLEC correction coefficient
    and full pressure correction (``relax_pressure`` is then ignored).
    Returns ``(state, info)`` like :func:`fipymodel.coupled.solve_steady_coupled`.
    """
    if variant not in ("simple", "simplec"):
        raise ValueError(f"variant={variant!r} must be 'simple' or 'simplec'")
    _check_relaxation("relax_velocity", relax_velocity, allow_one=False)
    _check_relaxation("relax_pressure", relax_pressure)
    disc = model.disc
    ops = disc.ops
    mesh = disc.mesh
    state = state if state is not None else model.initial_state()
    alpha_u = float(relax_velocity)
    alpha_p = 1.0 if variant == "simplec" else float(relax_pressure)

    pc = fipy.CellVariable(mesh=mesh, name="p'")
    if not disc.closed:
        pc.constrain(0.0, where=fipy.FaceVariable(mesh=mesh, value=ops.open) > 0.5)
    dc_face_var = fipy.FaceVariable(mesh=mesh, name="Dc_f")
    momentum_solver, correction_solver = DirectSolver(), DirectSolver()
    frozen = not disc.inertia and not model.variable_viscosity and model.micro is None
    cached = {}

    tol = {"momentum": tolerances.momentum, "continuity": tolerances.continuity}
    if model.micro is not None:
        tol["microinertia"] = tolerances.microinertia
    monitor = Monitor(tolerances=tol, growth_limit=tolerances.growth_limit,
                      max_iterations=tolerances.max_iterations, label=variant,
                      hint="lower relax_velocity (e.g. 0.7) and relax_pressure (e.g. 0.1)",
                      progress=progress, stagnation_window=SWEEPS_PER_HALVING)
    timers = {"assembly": 0.0}
    t_start = time.perf_counter()
    residuals = {}
    for iteration in range(tolerances.max_iterations + 1):
        t0 = time.perf_counter()
        eta_face = model.eta_face(state.J)
        if frozen and "mom" in cached:
            mom = cached["mom"]
        else:
            mom = disc.momentum(state, eta_face)
            cached["mom"] = mom
        D = disc.face_D(mom.a_p)
        state.flux = disc.face_flux(state, D)
        r_mom, r_cont = disc.relative_residuals(state, mom, eta_face, model.transpose_term)
        timers["assembly"] += time.perf_counter() - t0
        residuals = {"momentum": r_mom, "continuity": r_cont}
        if model.micro is not None:
            residuals["microinertia"] = model.micro.residual(state)
        if monitor.check(iteration, residuals):
            break
        if iteration == tolerances.max_iterations:
            monitor.not_converged(iteration, residuals, strict)
            break
        t0 = time.perf_counter()
        a_p = mom.a_p
        extra = (1.0 - alpha_u) / alpha_u * a_p
        bx = mom.bx - disc.vgrad_p[0](state.p) + extra * state.u
        by = mom.by - disc.vgrad_p[1](state.p) + extra * state.w
        if model.transpose_term:
            ((Txu, Txw), (Tyu, Tyw)), (cx, cy) = disc.transpose_operator(eta_face)
            bx += Txu @ state.u + Txw @ state.w + cx
            by += Tyu @ state.u + Tyw @ state.w + cy
        if variant == "simplec":
            neighbours = -(np.asarray(mom.A.sum(axis=1)).ravel() - mom.A.diagonal())
            dc_cell = ops.volumes / (a_p / alpha_u - neighbours)
        else:
            dc_cell = alpha_u * ops.volumes / a_p
        dc_face = ops.interpolate_cell_field(dc_cell) * disc._not_wall
        timers["assembly"] += time.perf_counter() - t0
        try:
            if not (frozen and momentum_solver.factorizations):
                momentum_solver.factorize(mom.A + sp.diags(extra))
            u_star = momentum_solver.solve(bx)
            w_star = momentum_solver.solve(by)
            star = FlowState(u_star, w_star, state.p, state.flux, state.J)
            flux_star = disc.face_flux(star, D)
            if not (frozen and correction_solver.factorizations):
                t0 = time.perf_counter()
                dc_face_var.setValue(dc_face)
                L, _ = term_matrix(pressure_correction_term(dc_face_var), pc)
                if disc.closed:
                    col, row = disc.mean_pressure_border()
                    L = sp.bmat([[L, col], [row, None]])
                timers["assembly"] += time.perf_counter() - t0
                correction_solver.factorize(L)
            rhs = ops.S @ flux_star
            if disc.closed:
                rhs = np.append(rhs, 0.0)
            p_corr = correction_solver.solve(rhs)[:disc.nc]
        except LinearSolveError as exc:
            raise SolverDivergedError("diverged-linear-solve", iteration, residuals,
                                      "lower the relaxation factors", str(exc)) from exc
        state.u = u_star - dc_cell * (disc.grad_p[0].M @ p_corr)
        state.w = w_star - dc_cell * (disc.grad_p[1].M @ p_corr)
        state.p = state.p + alpha_p * p_corr
        state.flux = flux_star - dc_face * ops.areas * (disc.p_normal_grad.M @ p_corr)
        if model.micro is not None:
            t0 = time.perf_counter()
            state.J = model.micro.solve(state)
            timers["microinertia"] = timers.get("microinertia", 0.0) + time.perf_counter() - t0
    wall = time.perf_counter() - t_start
    lin = {k: momentum_solver.stats()[k] + correction_solver.stats()[k]
           for k in momentum_solver.stats() if k != "backend"}
    lin["backend"] = momentum_solver.used_backend
    info = {"solver": variant, "reason": monitor.reason, "converged": monitor.reason == "converged",
            "iterations": iteration, "residuals": residuals, "wall_time_s": wall,
            "time_assembly_s": timers["assembly"],
            "time_linear_s": lin["factor_time_s"] + lin["solve_time_s"],
            "time_microinertia_s": timers.get("microinertia", 0.0),
            "relax_velocity": alpha_u, "relax_pressure": alpha_p,
            **{f"linear_{k}": v for k, v in lin.items()}}
    info["time_other_s"] = wall - info["time_assembly_s"] - info["time_linear_s"] - info["time_microinertia_s"]
    return state, info
