"""The block-Newton solver: every balance of a model, coupled, with a line search.

Each iteration assembles the Newton system of all balances at the current
iterate (``newton_system.py``), solves it, and backtracks: the step is halved
while it makes the worst scale-free residual grow.  The balances after the
flow are unknowns of the Newton system (``coupled=True``) or updated after
each flow step by a segregated solve with the new fluxes and pressure
(Picard coupling).  The converged fields are those of SIMPLE: the same
residuals vanish.

Bounded unknowns (J) are projected onto their bounds (an iteration aid that
keeps the laws finite after a far-off step); the projected cells are
counted, the residuals are always evaluated at the returned (projected)
fields, and a state that needed projection in its last step is reported as
converged only if each projected cell meets its own equation to the
tolerance (a norm over all cells would hide a few clipped cells).
"""

from __future__ import annotations

import time

import numpy as np

from fipymodel.balances.base import State, StepContext
from fipymodel.laws.production import LawError
from fipymodel.laws.law_vocabulary import LawRangeError
from fipymodel.solvers.convergence import Monitor, SolverDivergedError, Tolerances, law_stop
from fipymodel.solvers.linear import DirectSolver, LinearSolveError
from fipymodel.solvers.iterative import IterativeSolver, KrylovSolveError
from fipymodel.solvers.linear_strategy import (DirectStrategy, IterativeStrategy, as_strategy,
                                               make_strategy)
from fipymodel.solvers.newton_system import NewtonSystem, assemble, forcing_term
from fipymodel.solvers.report import SolveReport
from fipymodel.solvers.transport_order import transport_order

__all__ = ["STEP_OVERSHOOT", "apply_correction", "solve_newton", "within_bounds"]

#: halvings of a Newton step before the line search gives up on improving
MAX_HALVINGS = 3
#: iterations in a row whose residuals are below the tolerances only for a
#: projected J before the solve stops with ``diverged-bounds`` (one more
#: Newton step from a projected iterate near the solution lands inside)
BOUNDS_PATIENCE = 3
#: Newton iterations without the worst residual falling to half its best before
#: them that stop a solve as ``diverged-stalled``: a converging Newton gains at
#: least 1/20 per iteration (the paper scene's linear rate); the compressible
#: channel with K = 0.5 from a cold start wandered at residual 1.0 for 200
#: iterations, and the wrong-sign grinding law ends in diverged-nan at 23 to 30
#: or here at 31 (by round-off: tests/test_grinding.py)
STALL_WINDOW = 30
#: a time step's coupled correction whose overshoot of a bound is at most this
#: fraction of its largest change in that unknown keeps its coupled step
#: (``within_bounds``).  paper-startup n = 200: J's corrections near the inlet
#: overshoot J0 by 1e-5 to 7e-3 of their change; at 1e-3, 25 of 29 keep their
#: coupled step, and the march takes 568 GMRES iterations against 601, 98 Newton
#: iterations both.  A steady solve cuts at any overshoot: on paper n = 200 this
#: fraction took 4 fine Newton iterations against 3 (6.2 s against 5.3 s)
STEP_OVERSHOOT = 1e-3


def segregated_update(model, state: State, ctx: StepContext, solver: DirectSolver) -> None:
    """Each balance after the flow solved for its unknowns, the others held fixed
    (a transport block's LU in its order along the flow, ``transport_order``)."""
    for balance in model.transported:
        for name, (A, b) in balance.segregated_system(state, ctx).items():
            solver.ordering = transport_order(A)        # None: the solver's own order
            state[name] = solver.solve(b, A)


def apply_correction(model, state: State, system: NewtonSystem, correction: dict, *,
                     ctx: StepContext = StepContext(), solver: DirectSolver | None = None,
                     report: SolveReport | None = None) -> int:
    """Add a Newton correction to ``state``; without the other balances in
    the correction, follow it by their segregated update (Picard).

    Bounded unknowns are projected (``Unknown.project``); returns the number
    of cells projected (``state.projected``: which, by field).
    """
    for unknown in model.flow.unknowns:
        state[unknown.name] = state[unknown.name] + correction[unknown.name]
    state.flux = system.flow.flux_of(state)
    t0 = time.perf_counter()
    if model.transported and not all(u.name in correction for u in model.unknowns):
        segregated_update(model, state, ctx, solver or transport_solver())
    else:
        for unknown in (u for balance in model.transported for u in balance.unknowns):
            state[unknown.name] = state[unknown.name] + correction[unknown.name]
    if report is not None and model.transported:
        report.timings.add(model.transported[0].name, time.perf_counter() - t0)
    state.projected = {}
    for unknown in model.unknowns:
        state[unknown.name], moved = unknown.projection(state[unknown.name])
        if moved.any():
            state.projected[unknown.name] = moved
    return sum(int(np.count_nonzero(moved)) for moved in state.projected.values())


def within_bounds(model, state: State, correction: dict,
                  tolerated: float = 0.0) -> tuple[dict, bool]:
    """The correction to take and whether it was cut to the flow's part.

    A coupled correction that moves a bounded unknown of the other balances out of
    its bounds (J below 1) by more than ``tolerated`` times its largest change in
    that unknown is cut to the flow's unknowns: the other balances are then
    updated by their segregated solve, which keeps them in range, where the
    projected coupled step can stall (the literal law's inverted funnel, n = 30:
    54 cells projected at every step up to the iteration limit).  A smaller
    overshoot is projected onto the bound with the rest of the coupled step (the
    cells are counted by ``apply_correction`` and must meet their own equations
    before the iterate is converged).  A steady solve tolerates none; a time step
    ``STEP_OVERSHOOT`` (``transient.implicit_euler_step``).
    """
    for unknown in (u for balance in model.transported for u in balance.unknowns):
        if unknown.bounded and unknown.name in correction:
            step = correction[unknown.name]
            trial = state[unknown.name] + step
            clipped, moved = unknown.project(trial)
            if moved and (np.max(np.abs(clipped - trial)) > tolerated * np.max(np.abs(step))):
                flow = {u.name for u in model.flow.unknowns}
                return {k: c for k, c in correction.items() if k in flow}, True
    return correction, False


def transport_solver() -> DirectSolver:
    """The direct solver of the transport matrices (COLAMD or the order along the flow,
    full pivoting)."""
    return DirectSolver(permc_spec="COLAMD", diag_pivot_thresh=1.0)


class _LineSearch:
    """Trial steps of one Newton correction: halved while the worst residual grows."""

    def __init__(self, model, coupled: bool, report: SolveReport):
        self.model = model
        self.coupled = coupled
        self.report = report
        #: (unknown, min, max) of the last trial's fields outside their expected range
        self.rejected_span = []
        self.transport = transport_solver()

    def assemble(self, state: State) -> NewtonSystem:
        return assemble(self.model, state, StepContext(), coupled=self.coupled,
                        timings=self.report.timings)

    def trial(self, state: State, system: NewtonSystem, correction: dict, step: float):
        """(trial, system, projected), or None if the trial is not finite."""
        trial = state.copy()
        self.rejected_span = []
        try:
            # divergence is expected here, and only here: a far-off trial may
            # overflow the laws; it is rejected (and counted), never silenced
            with np.errstate(over="raise", invalid="raise"):
                projected = apply_correction(
                    self.model, trial, system, {k: step * c for k, c in correction.items()},
                    solver=self.transport, report=self.report)
                for unknown in self.model.unknowns:
                    lo, hi = float(np.min(trial[unknown.name])), float(np.max(trial[unknown.name]))
                    if lo < unknown.expected[0] or hi > unknown.expected[1]:
                        self.rejected_span.append((unknown, lo, hi))
                return trial, self.assemble(trial), projected
        except LawError:
            raise
        except (FloatingPointError, LinearSolveError):
            self.report.counters.nonfinite_trial_steps += 1
            return None

    def step(self, state: State, system: NewtonSystem, correction: dict, first: bool):
        """The accepted (step, trial, system, projected), or None if every trial overflowed."""
        merit = max(system.residuals.values())
        accepted = None
        for attempt in range(MAX_HALVINGS + 1):
            step = 0.5 ** attempt
            result = self.trial(state, system, correction, step)
            if result is not None:
                accepted = (step,) + result
                if max(result[1].residuals.values()) <= merit or first:
                    break
        self.last_step = step
        return accepted


def solve_newton(model, state: State | None = None, *, tolerances: Tolerances = Tolerances(),
                 solver: DirectStrategy | IterativeStrategy | DirectSolver | IterativeSolver
                 | None = None, strict: bool = True,
                 progress=None, linear_backend: str = "auto", reuse: bool = True,
                 coupled: bool = True, inexact: bool = True,
                 veto_projected: bool = True) -> tuple[State, SolveReport]:
    """Steady state of every balance by Newton steps: ``(state, report)``.

    The other balances enter through block-preconditioned GMRES (only the
    flow block is factorised: a direct 4-field factorisation took SuperLU
    840 s instead of 8 s at n = 100).  ``coupled=False`` updates them by one
    segregated solve after each flow step instead (Picard: same answer, more
    iterations).  ``linear_backend`` and ``reuse`` choose the linear solver
    (``linear.py``; ``iterative``: GMRES with AMG, ``iterative.py``).
    ``inexact``: GMRES stops at the Eisenstat-Walker forcing term
    (``newton_system.forcing_term``) instead of 1e-10.  None of these change
    the converged answer.

    Each step is backtracked (halved up to ``MAX_HALVINGS`` times while the
    worst residual grows); trial states are evaluated with floating-point
    overflow and invalid operations raising, so a trial that leaves the range
    where the laws are finite is rejected, halved and counted.  Residuals
    below the tolerances with cells projected in the last step are not
    convergence unless each of those cells meets its own equation to the
    tolerance (``NewtonSystem.settled_where_projected``); after
    ``BOUNDS_PATIENCE`` such iterations the solve raises
    :class:`SolverDivergedError` with ``diverged-bounds``, and with
    ``diverged-law`` when a user law returns NaN/inf.  ``veto_projected=False``
    (a coarse level's first guess, which the finer grid's solve corrects) ends
    the solve there all the same; the report counts the projected cells.
    """
    warm = state is not None              # a given first guess (a coarse level's answer)
    state = state if state is not None else model.initial_state()
    own_solver = solver is None
    solver = as_strategy(solver) if solver is not None else make_strategy(
        linear_backend, reuse=reuse, cells=model.disc.nc, closed=model.disc.closed)
    report = SolveReport(solver="coupled")
    limits = tolerances.for_residuals(_residual_names(model))
    monitor = Monitor(tolerances=limits,
                      growth_limit=tolerances.growth_limit,
                      max_iterations=tolerances.max_iterations, label="coupled",
                      hint=("the Newton iteration diverged: try solver='simple' or a "
                            "pseudo-transient start (transient run), or check the parameters"
                            if getattr(model.disc, "medium", None) is None else
                            "the Newton iteration diverged: try a pseudo-transient start "
                            "(transient run), solver='simplec' (relax_velocity=0.8), a "
                            "stiffer medium (larger K, smaller delta), face_density='upwind', "
                            "or check the density law"),
                      progress=progress, history=report.history,
                      stall_window=STALL_WINDOW)
    search = _LineSearch(model, coupled, report)
    t_start = time.perf_counter()
    system = _first_system(search, state)
    vetoes = 0                        # consecutive converged verdicts undone by projection
    iteration = 0
    previous = eta = None             # the last worst residual and forcing term
    for iteration in range(tolerances.max_iterations + 1):
        projected = report.counters.projected_cells_last_iteration
        if monitor.check(iteration, system.residuals):
            if not projected or not veto_projected or system.settled_where_projected(
                    state.projected, monitor.tolerances):
                break
            # below the tolerances only for a projected field off its equation: not a solution
            vetoes += 1
            monitor.veto(iteration, f"{projected} cells were projected onto their "
                                    "bounds in the last step")
            if vetoes >= BOUNDS_PATIENCE:
                raise _bounds_stop(model, iteration, system.residuals, projected)
        else:
            vetoes = 0
        if iteration == tolerances.max_iterations:
            monitor.not_converged(iteration, system.residuals, strict,
                                  f"; {projected} cells were projected onto their bounds "
                                  "in the last step" if projected else "")
            break
        worst = max(system.residuals.values())
        # inexact only from a given first guess or once Newton takes full steps: in
        # a damped (far-off) phase an inexact correction can lead astray (eta*/eta0 =
        # 1e6 diverged from the cold start and needed the pseudo-transient start:
        # 413 s instead of 8.5 s)
        full_steps = search.last_step == 1.0 if iteration > 0 else warm
        eta = (forcing_term(worst, previous, eta, min(limits.values()))
               if inexact and full_steps else None)
        previous = worst
        state, system = _newton_iteration(search, monitor, solver, state, system, iteration, eta)
    report.reason = monitor.reason
    report.iterations = iteration
    report.residuals = dict(system.residuals)
    report.linear = solver.stats()
    report.timings.linear = report.linear.factor_time + report.linear.solve_time
    report.linear += search.transport.stats()     # (its time is the balances')
    report.timings.total = time.perf_counter() - t_start
    if own_solver:
        solver.release()
    return state, report


def _residual_names(model) -> list[str]:
    names = ["momentum", "continuity"]
    for balance in model.transported:
        names.extend(balance.residual_names)
    return names


def _first_system(search: _LineSearch, state: State) -> NewtonSystem:
    """The system at the first guess, or the named stop if the laws fail there."""
    try:
        return search.assemble(state)
    except LawError as exc:
        raise law_stop(exc, 0, {}) from exc
    except LawRangeError as exc:
        # the law itself is wrong at the first guess: no other start can help
        raise SolverDivergedError("diverged-law", 0, {}, exc.hint, str(exc)) from exc
    except FloatingPointError as exc:
        raise SolverDivergedError("diverged-nan", 0, {},
                                  "the first guess is outside the range where the laws "
                                  "are finite", str(exc)) from exc


def _newton_iteration(search: _LineSearch, monitor: Monitor,
                      solver: DirectStrategy | IterativeStrategy,
                      state: State, system: NewtonSystem, iteration: int, rtol=None):
    """One correction (GMRES to ``rtol``) and its line search: the accepted (state, system)."""
    report = search.report
    try:
        correction = system.correction(solver, report.timings, rtol=rtol)
    except KrylovSolveError as exc:
        raise SolverDivergedError("diverged-linear-solve", iteration, system.residuals,
                                  "the iterative linear solver did not converge: use "
                                  "linear_solver='superlu' or 'pardiso' where the grid fits",
                                  str(exc)) from exc
    except LinearSolveError as exc:
        raise SolverDivergedError("diverged-linear-solve", iteration, system.residuals,
                                  "the Jacobian is singular: check the parameters "
                                  "for NaN/inf or a degenerate geometry", str(exc)) from exc
    report.counters.gmres_fallbacks += system.gmres_fallback
    report.counters.direct_solves += system.direct_solve
    correction, cut = within_bounds(search.model, state, correction)
    report.counters.segregated_steps += cut
    # backtracking on the worst scale-free residual: a full step that makes it
    # worse is halved (up to MAX_HALVINGS times).  The max(p, 0) switch and
    # upwind switches can otherwise trap Newton in a cycle (seen for alpha = 1e3).
    try:
        accepted = search.step(state, system, correction, first=iteration == 0)
    except LawError as exc:
        raise law_stop(exc, iteration + 1, system.residuals) from exc
    if accepted is None:
        monitor.reason = "diverged-nan"
        span = "".join(f" ({u.name} of the last trial in [{lo:.3g}, {hi:.3g}], outside "
                       f"{u.expected_label})" for u, lo, hi in search.rejected_span)
        raise SolverDivergedError(
            "diverged-nan", iteration + 1, system.residuals, monitor.hint,
            f"every trial step down to {search.last_step:g} of the Newton step overflowed or "
            f"gave NaN in the laws{span}")
    step, state, system, projected = accepted
    report.counters.damped_steps += step < 1.0
    report.counters.projected_cells_last_iteration = projected
    report.counters.projected_cells_total += projected
    return state, system


def _bounds_stop(model, iteration: int, residuals: dict, projected: int) -> SolverDivergedError:
    bounded = [u for u in model.unknowns if u.bounded]
    where = ", ".join(f"{u.name} in [{u.bounds[0]:g}, {u.bounds[1]:g}]" for u in bounded)
    return SolverDivergedError(
        "diverged-bounds", iteration, residuals,
        f"a law drives the fields out of the interval the model assumes for them ({where}): "
        "check its sign and parameters",
        f"the residuals are below the tolerances only with cells projected onto their bounds "
        f"({projected} cells in the last step, {BOUNDS_PATIENCE} iterations in a row)")
