"""The steady strategy: Newton from coarse-grid solutions, a pseudo-transient
start where a cold start diverges, or SIMPLE(C) sweeps.

With grid sequencing and no first guess the block-Newton solver starts from
the solution on coarser grids (``sequencing.coarse_levels``), interpolated;
a coarse level that stops is skipped (the requested grid starts from the
last good level, or from rest) and recorded.  A cold start that diverges is
retried from a pseudo-transient start (``continuation.py``) unless its reason
is ``max-iterations``, ``stagnated``, ``diverged-law`` or ``diverged-bounds``.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

from fipymodel.solvers.continuation import pseudo_transient_start
from fipymodel.solvers.convergence import (SolverDivergedError, SolverNotConvergedError,
                                           Tolerances)
from fipymodel.solvers.newton import solve_newton
from fipymodel.solvers.report import CoarseLevel, SolveReport
from fipymodel.solvers.sequencing import coarse_levels, interpolate_state
from fipymodel.solvers.simple import solve_simple

__all__ = ["SteadyStrategy", "solve_steady"]

log = logging.getLogger("fipymodel")

#: a coarse level only makes a first guess: it is solved to at least this
#: tolerance, so a tolerance below round-off stops on the requested grid
COARSE_TOLERANCE = 1e-12
#: reasons a pseudo-transient start cannot cure: a broken law stays broken,
#: and a solution outside the bounds stays outside
NOT_RETRIED = ("diverged-law", "diverged-bounds")


@dataclass(frozen=True)
class SteadyStrategy:
    """How to reach the steady state: the solver and its options."""

    solver: str = "coupled"
    tolerances: Tolerances = field(default_factory=Tolerances)
    linear_backend: str = "auto"
    grid_sequencing: bool = True
    continuation: bool = True
    relax_velocity: float = 0.9
    relax_pressure: float = 0.2


def solve_steady(model, strategy: SteadyStrategy, state=None, progress=None):
    """Steady state of ``model``: ``(state, report)``."""
    if strategy.solver != "coupled":
        return solve_simple(model, state, tolerances=strategy.tolerances,
                            variant=strategy.solver, relax_velocity=strategy.relax_velocity,
                            relax_pressure=strategy.relax_pressure, progress=progress)
    levels = []
    cold = state is None
    try:
        if cold and strategy.grid_sequencing:
            state, levels = _coarse_start(model, strategy)
        state, report = solve_newton(model, state, tolerances=strategy.tolerances,
                                     progress=progress, linear_backend=strategy.linear_backend)
    except SolverDivergedError as exc:
        if (not (cold and strategy.continuation) or isinstance(exc, SolverNotConvergedError)
                or exc.reason in NOT_RETRIED):
            raise
        log.warning("Newton from a cold start stopped (%s); retrying from a "
                    "pseudo-transient start", exc.reason)
        state, report = _continuation_solve(model, strategy, progress, first_failure=exc)
        levels = [level for level in levels if level[1] is None]     # the failures only
    report.absorb_coarse(levels)
    return state, report


def _continuation_solve(model, strategy: SteadyStrategy, progress, first_failure):
    """Newton from the end of a pseudo-transient march."""
    start, pt = pseudo_transient_start(model, linear_backend=strategy.linear_backend)
    pt.cold_start_failure = first_failure.reason
    state, report = solve_newton(model, start, tolerances=strategy.tolerances, progress=progress,
                                 linear_backend=strategy.linear_backend)
    report.continuation = pt
    report.timings.continuation = pt.wall_time
    report.timings.total += pt.wall_time
    return state, report


def _coarse_start(model, strategy: SteadyStrategy):
    """Solve on the coarse levels, coarsest first: the interpolated first guess
    and the levels as ``(CoarseLevel, report or None)``."""
    scene = model.scene
    ns = coarse_levels(scene.geometry, scene.n, scene.mask is not None)
    tol = strategy.tolerances.at_least(COARSE_TOLERANCE)
    state, previous, levels = None, None, []
    for n in ns:
        coarse = model.at_resolution(n)
        if coarse is None:
            return None, []
        if previous is not None:
            state = interpolate_state(previous[0], previous[1], coarse)
        started = time.perf_counter()
        try:
            state, report = solve_newton(coarse, state, tolerances=tol,
                                         linear_backend=strategy.linear_backend)
        except SolverDivergedError as exc:
            # a first guess is only a help: start from the last good level (or cold)
            log.warning("coarse level n=%d stopped (%s); the requested grid starts from %s",
                        n, exc.reason, f"n={previous[0].scene.n}" if previous else "rest")
            levels.append((CoarseLevel(n, None, time.perf_counter() - started, exc.reason), None))
            break
        levels.append((CoarseLevel(n, report.iterations, report.wall_time, report.reason), report))
        log.info("coarse level n=%d: %d iterations, %.2f s", n, report.iterations,
                 report.wall_time)
        previous = (coarse, state)
    if previous is None:
        return None, levels
    return interpolate_state(previous[0], previous[1], model), levels
