"""Coupled (monolithic) Newton solve of velocity, pressure and J.

Each iteration assembles a Newton step at the current iterate
(``newton_step.py``), solves it, and backtracks: the step is halved while it
makes the worst scale-free residual grow.  The microinertia J (when ground)
is part of the Newton system, or updated after each flow step with the
current fluxes and pressure (Picard coupling, ``couple_J=False``).  The
converged fields are those of SIMPLE: the same residuals vanish.

J iterates are projected onto ``model.J_bounds`` (an iteration aid that keeps
eta(J) finite after a far-off step); the projected cells are counted, the
residuals are always evaluated at the returned (projected) fields (the
convection term with the face fluxes those fields arrived with), and a state
that needed projection in its last step is never reported as converged.
"""

from __future__ import annotations

import time

import numpy as np

from .convergence import Monitor, SolverDivergedError, Tolerances
from .flow import FlowState
from .linsolve import DirectSolver, LinearSolveError
from .microinertia import ProductionLawError, bound_margin
from .newton_step import NewtonSystem, newton_flow_step

__all__ = ["NewtonSystem", "apply_correction", "newton_flow_step", "project_J",
           "solve_steady_coupled"]

#: halvings of a Newton step before the line search gives up on improving
MAX_HALVINGS = 3
#: iterations in a row whose residuals are below the tolerances only for a
#: projected J before the solve stops with ``diverged-bounds`` (one more
#: Newton step from a projected iterate near the solution lands inside)
BOUNDS_PATIENCE = 3


def project_J(model, J: np.ndarray) -> tuple[np.ndarray, int]:
    """``J`` clipped to ``model.J_bounds`` and the number of cells it moved
    by more than ``bound_margin(J0)`` (rounding at a bound is not counted)."""
    low, high = model.J_bounds
    clipped = np.clip(J, low, high)
    moved = np.abs(clipped - J) > bound_margin(model.scene.J0)
    return clipped, int(np.count_nonzero(moved))


def apply_correction(model, state: FlowState, system: NewtonSystem, correction,
                     *, dt=None, J_old=None, timers: dict | None = None) -> int:
    """Add a Newton correction to ``state``; without J in the correction,
    follow it by one J solve with the new fluxes and pressure (Picard).

    J is projected onto ``model.J_bounds`` (see :func:`project_J`); returns
    the number of cells projected.
    """
    state.u += correction[0]
    state.w += correction[1]
    state.p += correction[2]
    state.flux = model.disc.face_flux(state, system.D)
    # the discrete J of a built-in law lies in model.J_bounds (an M-matrix
    # transport with a sink toward 1 and inflow J0): projecting the iterate
    # keeps eta(J) finite when a far-off step (or a J solve with not yet
    # conservative fluxes) overshoots; the caller judges the result by the
    # count, so a fixed point outside the bounds is not hidden
    projected = 0
    if len(correction) == 4:
        state.J, projected = project_J(model, state.J + correction[3])
    elif model.micro is not None:
        t0 = time.perf_counter()
        state.J, projected = project_J(model, model.micro.solve(state, dt=dt, J_old=J_old))
        if timers is not None:
            timers["microinertia"] = timers.get("microinertia", 0.0) + time.perf_counter() - t0
    return projected


def solve_steady_coupled(model, state: FlowState | None = None, *,
                         tolerances: Tolerances = Tolerances(),
                         solver: DirectSolver | None = None, strict: bool = True,
                         progress=None, linear_backend: str = "auto", reuse: bool = True,
                         couple_J: bool = True, compact: bool = False):
    """Steady flow and J by Newton steps on (u, w, p, J).

    The J rows enter through block-preconditioned GMRES (only the flow block
    is factorised: a direct 4-field factorisation took SuperLU 840 s instead
    of 8 s at n = 100).  ``couple_J=False`` updates J by one solve after each
    flow step instead (Picard: same answer, more iterations).  ``compact=True`` drops
    the averaged-gradient part of the Rhie-Chow flux from the Jacobian (a
    third less LU fill, more iterations: measured 11 instead of 3 at n = 400;
    as a GMRES preconditioner of the full Jacobian it was slower still).  ``linear_backend`` and ``reuse`` choose the
    linear solver (linsolve.py).  None of these change the converged answer.

    Each step is backtracked (halved up to ``MAX_HALVINGS`` times while the
    worst residual grows); trial states are evaluated with floating-point
    overflow and invalid operations raising, so a trial that leaves the range
    where the laws are finite is rejected and halved, and counted.

    Returns ``(state, info)``; ``info`` has the reason, iterations, final
    residuals (of the returned fields), the time split, the linear-solver
    statistics and the counters ``damped_steps``, ``gmres_fallbacks`` (steps
    whose block GMRES failed: flow-only step + Picard J update),
    ``nonfinite_trial_steps``, ``projected_cells_last_iteration`` and
    ``projected_cells_total``.  Residuals below the tolerances with J
    projected in the last step are not convergence; after
    ``BOUNDS_PATIENCE`` such iterations the solve raises
    :class:`SolverDivergedError` with ``diverged-bounds``, and with
    ``diverged-law`` when a user production law returns NaN/inf.
    """
    state = state if state is not None else model.initial_state()
    own_solver = solver is None
    solver = solver or DirectSolver(backend=linear_backend, reuse=reuse)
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
    counts = {"damped_steps": 0, "gmres_fallbacks": 0, "nonfinite_trial_steps": 0,
              "projected_cells_last_iteration": 0, "projected_cells_total": 0}
    vetoes = 0                        # consecutive converged verdicts undone by projection
    rejected_J = []                   # J range of the trial being evaluated

    def assemble(trial):
        """The Newton system and residuals at ``trial`` (may raise FloatingPointError)."""
        system = newton_flow_step(model, trial, timers=timers, couple_J=couple_J,
                                  compact=compact)
        res = dict(zip(("momentum", "continuity", "microinertia"), system.residuals))
        if model.micro is not None and "microinertia" not in res:
            res["microinertia"] = model.micro.residual(trial)
        return system, res

    def try_step(correction, step):
        """(trial, system, residuals, projected), or None if the trial is not finite."""
        trial = state.copy()
        rejected_J.clear()
        try:
            # divergence is expected here, and only here: a far-off trial may
            # overflow the laws; it is rejected (and counted), never silenced
            with np.errstate(over="raise", invalid="raise"):
                projected = apply_correction(model, trial, system,
                                             tuple(step * c for c in correction), timers=timers)
                if trial.J is not None:
                    rejected_J.extend((float(np.min(trial.J)), float(np.max(trial.J))))
                trial_system, trial_residuals = assemble(trial)
        except ProductionLawError:
            raise
        except (FloatingPointError, LinearSolveError):
            counts["nonfinite_trial_steps"] += 1
            return None
        return trial, trial_system, trial_residuals, projected

    iteration = 0
    try:
        system, residuals = assemble(state)
    except ProductionLawError as exc:
        raise exc.stop(0, residuals) from exc
    except FloatingPointError as exc:
        raise SolverDivergedError("diverged-nan", 0, residuals,
                                  "the first guess is outside the range where the laws "
                                  "are finite", str(exc)) from exc
    for iteration in range(tolerances.max_iterations + 1):
        projected = counts["projected_cells_last_iteration"]
        if monitor.check(iteration, residuals):
            if not projected:
                break
            # below the tolerances only for a projected J: not a solution
            vetoes += 1
            monitor.veto(iteration, f"{projected} cells of J were projected onto their "
                                    "bounds in the last step")
            if vetoes >= BOUNDS_PATIENCE:
                raise _bounds_stop(model, iteration, residuals, projected)
        else:
            vetoes = 0
        if iteration == tolerances.max_iterations:
            monitor.not_converged(iteration, residuals, strict,
                                  f"; J was projected onto its bounds in {projected} cells "
                                  "in the last step" if projected else "")
            break
        try:
            correction = system.correction(solver, timers)
        except LinearSolveError as exc:
            raise SolverDivergedError("diverged-linear-solve", iteration, residuals,
                                      "the Jacobian is singular: check the parameters "
                                      "for NaN/inf or a degenerate geometry",
                                      str(exc)) from exc
        counts["gmres_fallbacks"] += system.gmres_fallback
        # backtracking on the worst scale-free residual: a full step that makes
        # it worse is halved (up to MAX_HALVINGS times).  The max(p, 0) switch and
        # upwind switches can otherwise trap Newton in a cycle (seen for alpha = 1e3).
        merit = max(residuals.values())
        accepted = None
        for attempt in range(MAX_HALVINGS + 1):
            step = 0.5 ** attempt
            try:
                result = try_step(correction, step)
            except ProductionLawError as exc:
                raise exc.stop(iteration + 1, residuals) from exc
            if result is not None:
                accepted = (step, result)
                if max(result[2].values()) <= merit or iteration == 0:
                    break
        if accepted is None:
            monitor.reason = "diverged-nan"
            span = ""
            if rejected_J and (rejected_J[0] < 1 or rejected_J[1] > model.scene.J0):
                span = (f" (J of the last trial in [{rejected_J[0]:.3g}, {rejected_J[1]:.3g}], "
                        f"outside [1, J0={model.scene.J0:g}])")
            raise SolverDivergedError(
                "diverged-nan", iteration + 1, residuals, monitor.hint,
                f"every trial step down to {step:g} of the Newton step overflowed or "
                f"gave NaN in the laws{span}")
        step, (state, system, residuals, projected) = accepted
        counts["damped_steps"] += step < 1.0
        counts["projected_cells_last_iteration"] = projected
        counts["projected_cells_total"] += projected
    wall = time.perf_counter() - t_start
    lin = solver.stats()
    if own_solver:
        solver.release()
    info = {"solver": "coupled", "reason": monitor.reason,
            "converged": monitor.reason == "converged",
            "iterations": iteration, "residuals": residuals, "wall_time_s": wall,
            "time_assembly_s": timers.get("assembly", 0.0) + timers.get("jacobian", 0.0),
            "time_linear_s": lin["factor_time_s"] + lin["solve_time_s"],
            "time_microinertia_s": timers.get("microinertia", 0.0),
            **counts, **{f"linear_{k}": v for k, v in lin.items()}}
    info["time_other_s"] = wall - info["time_assembly_s"] - info["time_linear_s"] - info["time_microinertia_s"]
    return state, info


def _bounds_stop(model, iteration: int, residuals: dict, projected: int) -> SolverDivergedError:
    low, high = model.J_bounds
    return SolverDivergedError(
        "diverged-bounds", iteration, residuals,
        "the production law drives J out of the interval the model assumes for it "
        f"([{low:g}, {high:g}]): check its sign and parameters",
        f"the residuals are below the tolerances only with J projected onto its bounds "
        f"({projected} cells in the last step, {BOUNDS_PATIENCE} iterations in a row)")
