"""Transient runs: implicit Euler in time, with an adaptive step.

Each step solves the implicit-Euler equations of every balance at ``t + dt``
(each balance with its ``TransientTerm``) by the block-Newton steps of the
steady solver, to the scene's tolerance.  With ``adaptive_dt`` the step
doubles per step (up to ``dt_max``) while a step converges in few iterations
and shrinks by 4 on a failed step (``timestep.StepController``); it is cut
to land exactly on each snapshot time, so reaching t = 105 from dt = 0.001
takes tens of steps, not 10^5.  With a ``time_tolerance`` dt follows the
local-error estimate instead (``timestep.ErrorController``): a step whose
estimate exceeds it is rejected and retried with a smaller dt.

Each snapshot's ``reason`` is computed from the steps that led to it:
``converged`` only if every step so far ended with the monitor's
``converged`` and every final residual within the tolerance; otherwise the
first failing step's reason (the monitor's, or ``not-converged`` when a
residual is above the tolerance) sticks to all later snapshots.

After each snapshot the march hands a :class:`Checkpoint` to ``on_snapshot``
(the result so far, and what continuing needs: the controller's dt, the
counters); ``march(resume=checkpoint)`` continues it with the same steps.
A resumed run's first step factorises afresh where the uninterrupted one
preconditions GMRES with its kept factorisation; with inexact Newton steps the
two agree below the step tolerance, not bit for bit (4e-9 in the fields on
tests/test_resume.py's run).

The linear systems take the scene's path (``linear_strategy.make_strategy``):
sparse direct with the kept factorisation, or the iterative path (GMRES with
the AMG block preconditioner, rebuilt per Newton iteration) by name or, for
``auto``, where the direct path does not fit (``linear_strategy.iterative_path``).
paper-startup, n = 100 / 200: direct 40.8 / 231.6 s, iterative 36.8 / 244.8 s
(82 / 83 Newton iterations against 76 / 77); snapshots within 6e-6 of each
other (relative, p at t = 0.00105; 2e-10 at t = 105).  The GMRES budget and the
convergence-rate refresh (``linear.budgeted_gmres``, ``DirectSolver.count_krylov``)
keep one factorisation over many steps.
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from fipymodel.balances.base import State, StepContext
from fipymodel.laws.production import LawError
from fipymodel.parameter_tables.solvers import TRANSIENT_PARAMETERS
from fipymodel.solvers.convergence import (Monitor, SolverDivergedError, SolverStagnatedError,
                                           law_stop)
from fipymodel.solvers.iterative import IterativeSolver
from fipymodel.solvers.linear_strategy import (DirectStrategy, IterativeStrategy, as_strategy,
                                               make_strategy)
from fipymodel.solvers.linear import DirectSolver, LinearSolveError
from fipymodel.solvers.newton import (STEP_OVERSHOOT, apply_correction, transport_solver,
                                       within_bounds)
from fipymodel.solvers.newton_system import assemble, forcing_term
from fipymodel.solvers.report import LinearStats, SnapshotRecord, Timings, TransientReport
from fipymodel.solvers.timestep import ErrorController, StepController, local_error

__all__ = ["march", "implicit_euler_step", "relative_state_change", "Checkpoint", "StepLog",
           "TRANSIENT_PARAMETERS", "pace_window"]

log = logging.getLogger("fipymodel")

MIN_DT = 1e-9



@dataclass
class StepResult:
    state: State
    iterations: int
    residuals: dict
    reason: str


def implicit_euler_step(model, old: State, dt: float, *, tolerance: float,
                        max_iterations: int = 30,
                        solver: DirectStrategy | IterativeStrategy | DirectSolver
                        | IterativeSolver | None = None,
                        inexact: bool = True) -> StepResult:
    """One implicit-Euler step from ``old`` (raises the monitor's stop if it fails).

    ``inexact``: each correction's GMRES stops at the Eisenstat-Walker forcing
    term (``newton_system.forcing_term``), not at 1e-10, and near the answer at
    a linear residual of a hundredth of the tolerance; the step still ends at the
    residual ``tolerance``.
    """
    solver = as_strategy(solver if solver is not None else DirectSolver(backend="auto"))
    transport = transport_solver()
    ctx = StepContext(dt, old)
    state = old.copy()
    names = list(model.flow.residual_names) + [n for b in model.transported
                                               for n in b.residual_names]
    # growth_floor=1: a step starts from the old state, whose residual can be
    # 1e-17 (a filled crusher at rest), so any growth test would call the
    # first Newton update a divergence; a bad step shows as NaN or as
    # max_iterations, and the caller then shortens dt
    monitor = Monitor(tolerances={n: tolerance for n in names}, label=f"step dt={dt:.3g}",
                      log_every=1e9, growth_floor=1.0, hint="reduce dt (or keep adaptive_dt on)")
    projected = 0
    previous = eta = None                 # the last worst residual and forcing term
    for it in range(max_iterations + 1):
        system = assemble(model, state, ctx)
        if monitor.check(it, system.residuals):
            if not projected or system.settled_where_projected(state.projected,
                                                               monitor.tolerances):
                return StepResult(state, it, system.residuals, monitor.reason)
            # small residuals of a field clipped onto its bounds off its equation
            # are not a solution
            monitor.veto(it, f"{projected} cells were projected onto their bounds")
        if it == max_iterations:
            monitor.not_converged(it, system.residuals)
        if inexact:
            worst = max(system.residuals.values())
            eta, previous = forcing_term(worst, previous, eta, tolerance, exact_last=False), worst
        correction, _ = within_bounds(model, state, system.correction(solver, Timings(), rtol=eta),
                                      STEP_OVERSHOOT)
        projected = apply_correction(model, state, system, correction, ctx=ctx, solver=transport)
    raise AssertionError("unreachable")


def relative_state_change(a: State, b: State, names) -> float:
    """Largest max-norm change of the fields ``names`` relative to each field's scale."""
    num = 0.0
    for name in names:
        x, y = a[name], b[name]
        scale = max(np.abs(x).max(), np.abs(y).max(), 1e-300)
        num = max(num, np.abs(x - y).max() / scale)
    return float(num)


@dataclass
class StepLog:
    """What the steps so far did: counts, the worst final residual, the first failure."""

    tolerance: float
    steps: int = 0
    iterations: int = 0
    largest_dt: float = 0.0
    worst_residual: float = 0.0
    reason: str = "converged"
    #: steps not accepted: a failed Newton solve, or a local error above time_tolerance
    rejected: int = 0
    #: the step count and time where the current pace window began (:meth:`slow_pace`)
    pace_steps: int = 0
    pace_time: float = 0.0

    def add(self, dt: float, iterations: int, residuals: dict, monitor_reason: str) -> None:
        """Count one accepted step; the first one that did not converge names the reason."""
        self.steps += 1
        self.iterations += iterations
        self.largest_dt = max(self.largest_dt, dt)
        worst = max(residuals.values(), default=0.0)
        self.worst_residual = max(self.worst_residual, worst)
        if self.reason == "converged":
            if monitor_reason != "converged":
                self.reason = monitor_reason
            elif not worst <= self.tolerance:
                self.reason = "not-converged"

    def slow_pace(self, t: float, t_end: float, max_steps: int) -> str | None:
        """Why the march cannot reach ``t_end`` within ``max_steps`` at its pace, or None.

        Every ``pace_window(max_steps)`` accepted steps the pace is measured:
        the mean dt of those steps, (t - t_window) / steps_window.  When the
        steps still needed at that pace, (t_end - t) / mean dt, are more than
        the budget left, max_steps - steps, the march would crawl into
        max_steps (a collapsed dt far above MIN_DT): it stops now instead.
        """
        window = self.steps - self.pace_steps
        if window < pace_window(max_steps):
            return None
        mean_dt = (t - self.pace_time) / window
        self.pace_steps, self.pace_time = self.steps, t
        left = max_steps - self.steps
        needed = (t_end - t) / mean_dt if mean_dt > 0 else np.inf
        if needed <= left * (1 + PACE_ROUNDING):
            return None
        return (f"the last {window} steps took a mean dt of {mean_dt:.3g}: at that pace the "
                f"{t_end - t:.6g} left to t = {t_end:g} needs {needed:.3g} more steps, and "
                f"{left} are left of max_steps={max_steps}")


#: the fewest steps over which ``StepLog.slow_pace`` measures a march's pace
PACE_MIN_WINDOW = 10
#: relative slack of the pace's step count (a march of exactly max_steps is not stopped
#: by the rounding of t_end - t)
PACE_ROUNDING = 1e-9


def pace_window(max_steps: int) -> int:
    """Steps in one pace measurement: a hundredth of ``max_steps``, at least
    ``PACE_MIN_WINDOW`` (1,000 for the default 100,000)."""
    return max(PACE_MIN_WINDOW, max_steps // 100)


@dataclass
class Checkpoint:
    """Where a march stands after a snapshot: what writing the result so far and
    continuing the march exactly need (``march(on_snapshot=..., resume=...)``).

    ``times``: every planned snapshot time; ``states``: the snapshots done;
    ``report``: their records and the steps, largest dt, linear work and wall
    time so far; ``dt``: the step controller's next step; ``log``: the step
    counters and the first failing step's reason; ``previous``: the fields
    x_{n-1} before the last step and ``last_step`` its dt (the local-error
    estimate's history; None: none, e.g. before the first step).
    """

    times: list[float]
    states: list[State]
    report: TransientReport
    dt: float
    log: StepLog
    previous: dict[str, np.ndarray] | None = None
    last_step: float = 0.0

    @property
    def time(self) -> float:
        """The time of the last snapshot (0 before the first)."""
        return self.report.snapshots[-1].time if self.report.snapshots else 0.0

    @property
    def snapshots_done(self) -> int:
        return len(self.states)

    @property
    def complete(self) -> bool:
        return len(self.states) == len(self.times)


def _check_continues(start: Checkpoint, times: list[float]) -> None:
    """Refuse a checkpoint whose snapshots are not the first of ``times``."""
    done = [record.time for record in start.report.snapshots]
    if (len(done) != len(start.states) or len(done) > len(times)
            or not np.allclose(done, times[:len(done)], rtol=1e-9, atol=0.0)):
        raise ValueError(f"resume: the checkpoint's snapshot times {done} are not the first "
                         f"of times={list(times)}")


def _copy(fields: dict | None) -> dict | None:
    return None if fields is None else {name: values.copy() for name, values in fields.items()}


def _total(*stats: LinearStats) -> LinearStats:
    out = LinearStats()
    for s in stats:
        out += s
    return out


#: ``march(time_tolerance=SCENE)``: the scene's ``time_tolerance``
SCENE = "scene"


def march(model, *, times: list[float], dt: float, dt_max: float, adaptive_dt: bool,
          tolerance: float, initial: str, linear_backend: str = "auto", progress=None,
          on_snapshot: Callable[[Checkpoint], None] | None = None,
          resume: Checkpoint | None = None, max_steps: int = 100_000,
          time_tolerance: float | None | str = SCENE) -> tuple[list[State], TransientReport]:
    """March from the ``initial`` state (or ``resume``'s last snapshot) through the snapshot ``times``.

    After each snapshot ``on_snapshot(checkpoint)`` receives a
    :class:`Checkpoint` (a copy: the march does not change it later).
    ``resume=checkpoint`` (one received so, or read back from a file) continues
    from its last snapshot with the steps of the uninterrupted march: the
    controller's dt, the counters and the wall time carry on (module docstring).

    Returns the state at each time and the :class:`TransientReport` (one
    :class:`SnapshotRecord` per time, the steps taken, the largest dt and the
    relative change between the last two snapshots).  ``max_steps`` time steps at
    most (``max-steps``: SolverDivergedError), and the march stops as soon as
    its pace says it cannot reach the last time within them
    (:meth:`StepLog.slow_pace`).

    ``time_tolerance`` (default: the scene's; None: the growth of
    ``StepController``): dt from each step's local-error estimate
    (``timestep.local_error``, ``timestep.ErrorController``), a step above it
    rejected and retried; each snapshot records the largest estimate of the
    steps since the one before (``SnapshotRecord.time_error_estimate``; NaN
    without a time_tolerance) and the steps rejected so far.
    """
    if time_tolerance == SCENE:
        time_tolerance = getattr(getattr(model, "scene", None), "time_tolerance", None)
    if time_tolerance is not None and not adaptive_dt:
        raise ValueError(f"time_tolerance={time_tolerance} chooses dt: it needs adaptive_dt=True")
    start = resume or Checkpoint(list(times), [], TransientReport(initial_state=initial), dt,
                                 StepLog(tolerance=tolerance))
    _check_continues(start, times)
    state = start.states[-1].copy() if start.states else model.initial_state(initial)
    names = [u.name for u in model.unknowns]
    t = start.time
    control = (StepController(start.dt, dt_max, min_dt=MIN_DT, adaptive=adaptive_dt)
               if time_tolerance is None
               else ErrorController(start.dt, dt_max, time_tolerance, min_dt=MIN_DT))
    previous, last_step = start.previous, start.last_step       # x_{n-1}, dt_n
    # the snapshot records hold the estimate with a time_tolerance only (NaN: as before)
    recorded = (lambda e: float("nan")) if time_tolerance is None else float
    # direct path: one factorisation serves many Newton iterations and steps: the
    # last one preconditions GMRES on the new Jacobian (the step is the Newton step
    # to GMRES's tolerance), refreshed when its GMRES gets slow or fails
    # (``DirectSolver.count_krylov``, ``DirectSolver.reuse``);
    # the iterative path (by name, or ``auto`` on large grids) keeps nothing
    solver = make_strategy(linear_backend, cells=model.disc.nc, closed=model.disc.closed,
                           reuse=True)
    t0 = time.perf_counter() - start.report.wall_time
    steps_log = dataclasses.replace(start.log)
    report = copy.deepcopy(start.report)
    earlier_linear = report.linear
    states = list(start.states)
    last_residuals = dict(report.snapshots[-1].residuals) if report.snapshots else {}
    for target in times[len(states):]:
        interval_error = float("nan")       # the largest estimate since the last snapshot
        while t < target * (1 - 1e-12):
            if steps_log.steps >= max_steps:
                raise SolverDivergedError(
                    "max-steps", steps_log.steps, last_residuals,
                    "raise max_steps, or allow larger steps (dt_max, adaptive_dt = true)",
                    f"{max_steps} time steps reached t = {t:.6g} of {times[-1]:g}")
            step = control.step_to(t, target)
            try:
                result = implicit_euler_step(model, state, step, tolerance=tolerance,
                                             solver=solver)
            except SolverStagnatedError:
                raise                       # round-off: a smaller dt cannot help
            except LawError as exc:
                raise law_stop(exc, steps_log.steps, last_residuals) from exc
            except (SolverDivergedError, LinearSolveError, FloatingPointError) as exc:  # noqa: PERF203
                if not control.failed(step):
                    raise SolverDivergedError(
                        "diverged-time-step", steps_log.steps, getattr(exc, "residuals", {}),
                        "use a smaller dt" + ("" if adaptive_dt else " or adaptive_dt=true"),
                        f"the step from t={t:.6g} with dt={step:.3g} failed: {exc}") from exc
                log.info("step from t=%.6g failed (dt=%.3g: %s); retrying with dt=%.3g", t, step,
                         exc, control.dt)
                steps_log.rejected += 1
                continue
            old, new = ({n: s[n] for n in names} for s in (state, result.state))
            estimate = (float("nan") if previous is None
                        else local_error(previous, old, new, last_step, step))
            if time_tolerance is not None and not control.judge(step, estimate):
                steps_log.rejected += 1
                if control.dt < MIN_DT:
                    raise SolverDivergedError(
                        "diverged-time-step", steps_log.steps, last_residuals,
                        "raise time_tolerance", f"the step from t={t:.6g} with dt={step:.3g} "
                        f"has a local error {estimate:.3g} above time_tolerance={time_tolerance:g} "
                        f"and dt={control.dt:.3g} would be below {MIN_DT:g}")
                log.debug("step from t=%.6g rejected (dt=%.3g: error %.3g); retrying with dt=%.3g",
                          t, step, estimate, control.dt)
                continue
            previous, last_step = old, step
            state, t, last_residuals = result.state, t + step, result.residuals
            log.debug('t=%.4g dt=%.3g its=%d', t, step, result.iterations)
            steps_log.add(step, result.iterations, last_residuals, result.reason)
            interval_error = float(np.fmax(interval_error, estimate))
            if progress is not None:
                progress(steps_log.steps, {"t": t, **last_residuals})
            slow = steps_log.slow_pace(t, times[-1], max_steps)
            if slow is not None:
                raise SolverDivergedError(
                    "max-steps", steps_log.steps, last_residuals,
                    "raise max_steps if the pace may recover, or find what keeps dt small "
                    "(fipymodel run --verbose logs the failed steps)", slow)
            if time_tolerance is None:
                control.accepted(step, result.iterations)
        if states:
            report.relative_change_last_snapshots = relative_state_change(state, states[-1], names)
            report.relative_change_times = (report.snapshots[-1].time, t)
        states.append(state.copy())
        wall = time.perf_counter() - t0
        report.snapshots.append(SnapshotRecord(t, steps_log.reason, steps_log.worst_residual,
                                               steps_log.steps, steps_log.iterations,
                                               dict(last_residuals), wall,
                                               recorded(interval_error), steps_log.rejected))
        log.info("snapshot t=%.6g after %d steps (%.1f s): %s", t, steps_log.steps, wall,
                 steps_log.reason)
        report.steps, report.largest_dt = steps_log.steps, steps_log.largest_dt
        report.rejected_steps = steps_log.rejected
        report.linear, report.wall_time = _total(earlier_linear, solver.stats()), wall
        if on_snapshot is not None:
            on_snapshot(Checkpoint(list(times), list(states), copy.deepcopy(report), control.dt,
                                   dataclasses.replace(steps_log), _copy(previous), last_step))
    return states, report
