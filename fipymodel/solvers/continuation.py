"""Pseudo-transient continuation: a first guess for Newton where a cold start diverges.

Implicit-Euler steps of  d(v, J)/dt + R(v, p, J) = 0  from the filled crusher
at rest (v = 0, J = J0), with dt growing as the iterate settles (doubled
after a step that converged in few Newton iterations, quartered after a
failed one: switched evolution relaxation).  The march stops when dt reaches
``dt_max`` or the relative change per step falls below ``change_tol``; its
state lies inside the basin of the steady Newton iteration.  A march that
reaches ``max_steps`` first is recorded as not settled
(``continuation_settled = 0``, with a warning).  The time path is
not accurate (large steps, loose tolerance): only its end point is used.

A compressible medium marches with its mass storage (the transient's steps,
``V (rho - rho_old) / dt`` in continuity, ``V (rho v - rho_old v_old) / dt`` in
momentum): its change per step counts as settled only per unit pseudo-time,
``change < change_tol min(1, dt / dt0)``, so a march held at steps shorter
than dt0 by failures (strong compaction) is not called settled.

A step whose iterate overflows or turns invalid (NaN) raises inside the step
(``np.errstate``: divergence is expected there, and only there) and counts as
failed; ``continuation_nonfinite_steps`` records how many failed that way.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from fipymodel.balances.base import State
from fipymodel.laws.production import LawError
from fipymodel.solvers.convergence import SolverDivergedError, law_stop
from fipymodel.solvers.linear_strategy import make_strategy
from fipymodel.solvers.linear import LinearSolveError
from fipymodel.solvers.report import ContinuationReport
from fipymodel.solvers.timestep import StepController
from fipymodel.solvers.transient import implicit_euler_step, relative_state_change

__all__ = ["pseudo_transient_start"]

log = logging.getLogger("fipymodel")


def pseudo_transient_start(model, *, dt0: float = 1e-2, dt_max: float = 1e4,
                           change_tol: float = 1e-3, tolerance: float = 1e-6,
                           max_steps: int = 200,
                           linear_backend: str = "auto") -> tuple[State, ContinuationReport]:
    """March from rest to a near-steady state: ``(state, report)``."""
    t0 = time.perf_counter()
    state = model.initial_state("filled")
    names = [u.name for u in model.unknowns]
    solver = make_strategy(linear_backend, cells=model.disc.nc, closed=model.disc.closed)
    control = StepController(dt0, dt_max, min_dt=1e-8)
    t, steps, failures, nonfinite = 0.0, 0, 0, 0
    change, dt = float("inf"), dt0
    compressible = getattr(model.disc, "medium", None) is not None

    def settles(dt: float) -> bool:
        return change < change_tol * (min(1.0, dt / dt0) if compressible else 1.0)
    while steps < max_steps:
        dt = control.dt
        try:
            with np.errstate(over="raise", invalid="raise"):
                result = implicit_euler_step(model, state, dt, tolerance=tolerance, solver=solver)
        except LawError as exc:
            raise law_stop(exc, steps, {}) from exc
        except (SolverDivergedError, LinearSolveError, FloatingPointError) as exc:
            failures += 1
            nonfinite += isinstance(exc, FloatingPointError)
            if not control.failed(dt):
                raise SolverDivergedError(
                    "diverged-continuation", steps, getattr(exc, "residuals", {}),
                    "the scene may have no steady state: run it as a transient",
                    f"pseudo-transient steps failed down to dt = {dt * control.shrink:.1e}: "
                    f"{exc}") from exc
            continue
        change = relative_state_change(result.state, state, names)
        state, t, steps = result.state, t + dt, steps + 1
        if dt >= dt_max or settles(dt):
            break
        control.accepted(dt, result.iterations)
    solver.release()
    settled = control.dt >= dt_max or settles(dt)
    if not settled:
        log.warning("pseudo-transient start did not settle in %d steps (last relative change "
                    "%.1e per step): Newton starts from an unsettled state", steps, change)
    report = ContinuationReport(steps=steps, failed_steps=failures, nonfinite_steps=nonfinite,
                                settled=settled, time=t, last_change=change,
                                wall_time=time.perf_counter() - t0)
    log.info("pseudo-transient start: %d steps to t = %.3g (last change %.1e), %.1f s",
             steps, t, change, report.wall_time)
    return state, report
