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

A step whose iterate overflows or turns invalid (NaN) raises inside the step
(``np.errstate``: divergence is expected there, and only there) and counts as
failed; ``continuation_nonfinite_steps`` records how many failed that way.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from .convergence import SolverDivergedError
from .linsolve import DirectSolver, LinearSolveError
from .microinertia import ProductionLawError
from .transient import implicit_euler_step, relative_state_change

__all__ = ["pseudo_transient_start"]

log = logging.getLogger("fipymodel")


def pseudo_transient_start(model, *, dt0: float = 1e-2, dt_max: float = 1e4,
                           change_tol: float = 1e-3, tolerance: float = 1e-6,
                           max_steps: int = 200, linear_backend: str = "auto"):
    """March from rest to a near-steady state: ``(state, info)``."""
    t0 = time.perf_counter()
    state = model.initial_state("filled")
    solver = DirectSolver(backend=linear_backend)
    dt, t, steps, failures, nonfinite = dt0, 0.0, 0, 0, 0
    change = float("inf")
    while steps < max_steps:
        try:
            with np.errstate(over="raise", invalid="raise"):
                new, its, _ = implicit_euler_step(model, state, dt, tolerance=tolerance,
                                                  solver=solver)
        except ProductionLawError as exc:
            raise exc.stop(steps, {}) from exc
        except (SolverDivergedError, LinearSolveError, FloatingPointError) as exc:
            failures += 1
            nonfinite += isinstance(exc, FloatingPointError)
            dt *= 0.25
            if dt < 1e-8:
                raise SolverDivergedError(
                    "diverged-continuation", steps, getattr(exc, "residuals", {}),
                    "the scene may have no steady state: run it as a transient",
                    f"pseudo-transient steps failed down to dt = {dt:.1e}: {exc}") from exc
            continue
        change = relative_state_change(new, state)
        state, t, steps = new, t + dt, steps + 1
        if dt >= dt_max or change < change_tol:
            break
        if its <= 5:
            dt = min(2 * dt, dt_max)
    solver.release()
    settled = dt >= dt_max or change < change_tol
    if not settled:
        log.warning("pseudo-transient start did not settle in %d steps (last relative change "
                    "%.1e per step): Newton starts from an unsettled state", steps, change)
    info = {"continuation_steps": steps, "continuation_failed_steps": failures,
            "continuation_settled": settled,
            "continuation_nonfinite_steps": nonfinite,
            "continuation_time": t, "continuation_last_change": change,
            "time_continuation_s": time.perf_counter() - t0}
    log.info("pseudo-transient start: %d steps to t = %.3g (last change %.1e), %.1f s",
             steps, t, change, info["time_continuation_s"])
    return state, info
