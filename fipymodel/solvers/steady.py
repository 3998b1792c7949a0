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

import dataclasses
import logging
import time
from dataclasses import dataclass, field

from fipymodel.laws.viscosity import ViscosityError
from fipymodel.parameter_tables.solvers import SIMPLE_PARAMETERS, SOLVER, STEADY_PARAMETERS
from fipymodel.solvers.acceptance import check_steady_state_exists, rejection, wrong_branch_error
from fipymodel.solvers.continuation import pseudo_transient_start
from fipymodel.solvers.convergence import (SolverDivergedError, SolverNotConvergedError,
                                           Tolerances)
from fipymodel.solvers.newton import solve_newton
from fipymodel.solvers.report import CoarseLevel
from fipymodel.solvers.sequencing import coarse_levels, interpolate_state
from fipymodel.solvers.simple import solve_simple
from fipymodel.solvers.thermal_fold import (FIRST_ITERATIONS, branch, heating_continuation,
                                            runs_away)

__all__ = ["SteadyStrategy", "solve_steady", "STEADY_PARAMETERS"]

#: the declared defaults, which :class:`SteadyStrategy` starts from
_DEFAULT = {p.name: p.default for p in STEADY_PARAMETERS + SIMPLE_PARAMETERS}

log = logging.getLogger("fipymodel")

#: a coarse level only makes a first guess: it is solved to this tolerance (or the
#: scene's, if looser), far below its own discretisation error (~1e-2) and above
#: round-off; the requested grid then meets the scene's tolerance.  Paper n = 200:
#: coarse iterations 9, 5, 4 at 1e-8, 7, 4, 3 at 1e-5, 5, 2, 3 at 1e-3, the same 3
#: fine iterations; fields equal to 4e-10 (1e-5) and 1.3e-10 (1e-3, against 1e-5);
#: 9.10 -> 8.15 s from 1e-5 to 1e-3 (benchmark_steady.py --baseline a6a3d8a, paper
#: and paper-micropolar at n = 100, 200: 0.90-0.98, the same fine iterations)
COARSE_TOLERANCE = 1e-3
#: reasons a pseudo-transient start cannot cure: a broken law stays broken,
#: and a solution outside the bounds stays outside
NOT_RETRIED = ("diverged-law", "diverged-bounds")


@dataclass(frozen=True)
class SteadyStrategy:
    """How to reach the steady state: the solver and its options."""

    solver: str = _DEFAULT["solver"]
    tolerances: Tolerances = field(default_factory=Tolerances)
    linear_backend: str = _DEFAULT["linear_solver"]
    grid_sequencing: bool = _DEFAULT["grid_sequencing"]
    continuation: bool = _DEFAULT["continuation"]
    relax_velocity: float = _DEFAULT["relax_velocity"]
    relax_pressure: float = _DEFAULT["relax_pressure"]

    def __post_init__(self):
        SOLVER.check(self.solver)


def solve_steady(model, strategy: SteadyStrategy, state=None, progress=None):
    """Steady state of ``model``: ``(state, report)``, checked by the balances
    (``acceptance.py``): a scene without a steady state stops before solving, a
    spurious branch from a cold start is retried from a pseudo-transient start."""
    check_steady_state_exists(model)
    cold = state is None
    state, report = _solve(model, strategy, state, progress)
    why = rejection(model, state)
    retry = (cold and strategy.continuation and strategy.solver == "coupled"
             and report.continuation is None)
    if why is not None and retry:
        log.warning("the converged state is rejected (%s); retrying from a pseudo-transient "
                    "start", why)
        first = wrong_branch_error(report, why, tried_from_rest=False)
        spent = report.timings.total
        state, report = _continuation_solve(model, strategy, progress, first_failure=first)
        report.timings.total += spent
        why = rejection(model, state)
    if why is not None:
        raise wrong_branch_error(report, why, tried_from_rest=report.continuation is not None)
    return state, report


def _solve(model, strategy: SteadyStrategy, state, progress):
    """The strategy's steady solve, unchecked: ``(state, report)``."""
    if strategy.solver != "coupled":
        try:
            return solve_simple(model, state, tolerances=strategy.tolerances,
                                variant=strategy.solver, relax_velocity=strategy.relax_velocity,
                                relax_pressure=strategy.relax_pressure, progress=progress)
        except (SolverDivergedError, ViscosityError):
            # (a runaway T underflows eta = eta(J) exp(-beta T): a ViscosityError)
            if runs_away(model):
                # a fold or SIMPLE's own failure? continuation in Ec (coupled) tells:
                # it raises no-steady-state above a fold and returns below one
                heating_continuation(model, strategy.tolerances, progress=progress,
                                     linear_backend=strategy.linear_backend)
                log.warning("%s stopped although a steady state exists (continuation in Ec "
                            "found it): use solver='coupled'", strategy.solver)
            raise
    levels = []
    cold = state is None
    # a scene that may have passed a thermal fold gets a short first attempt:
    # if it fails, continuation in Ec decides (``thermal_fold.py``)
    first = (dataclasses.replace(strategy, tolerances=dataclasses.replace(
        strategy.tolerances, max_iterations=min(strategy.tolerances.max_iterations,
                                                FIRST_ITERATIONS)))
             if cold and strategy.continuation and runs_away(model) else strategy)
    try:
        if cold and strategy.grid_sequencing:
            state, levels = _coarse_start(model, first)
        state, report = solve_newton(model, state, tolerances=first.tolerances,
                                     progress=progress, linear_backend=strategy.linear_backend)
    except SolverDivergedError as exc:
        if (not (cold and strategy.continuation) or isinstance(exc, SolverNotConvergedError)
                or exc.reason in NOT_RETRIED):
            if not (cold and strategy.continuation and runs_away(model)):
                raise
        levels = [level for level in levels if level[1] is None]     # the failures only
        if runs_away(model):
            # above a thermal fold a pseudo-transient march runs away: follow Ec instead
            log.warning("Newton from a cold start stopped (%s); following the steady branch "
                        "by continuation in Ec from Ec = 0", exc.reason)
            state, report = heating_continuation(model, strategy.tolerances, progress=progress,
                                                 linear_backend=strategy.linear_backend)
        else:
            log.warning("Newton from a cold start stopped (%s); retrying from a "
                        "pseudo-transient start", exc.reason)
            state, report = _continuation_solve(model, strategy, progress, first_failure=exc)
    if runs_away(model) and model.scene.thermal_branch == "off":
        report.thermal_branch = "not checked (thermal_branch = 'off')"
    elif runs_away(model):
        started = time.perf_counter()        # one LU: part of the run's time
        report.thermal_branch = branch(model, state)
        report.timings.total += time.perf_counter() - started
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
    ns = coarse_levels(scene.section, scene.n, scene.mask is not None)
    tol = strategy.tolerances.at_least(COARSE_TOLERANCE)
    # a named iterative solver is for the requested grid; a coarse level takes auto's
    # choice for its size (direct where it fits, and faster on small grids: paper
    # from rest at n = 20 and 50, 0.8 and 1.4 s direct against 0.9 and 1.8 s iterative)
    backend = "auto" if strategy.linear_backend == "iterative" else strategy.linear_backend
    state, previous, levels = None, None, []
    for n in ns:
        coarse = model.at_resolution(n)
        if coarse is None:
            return None, []
        if previous is not None:
            state = interpolate_state(previous[0], previous[1], coarse)
        started = time.perf_counter()
        try:
            state, report = solve_newton(coarse, state, tolerances=tol, linear_backend=backend,
                                         veto_projected=False)
        except SolverDivergedError as exc:
            # a first guess is only a help: start from the last good level (or cold)
            log.warning("coarse level n=%d stopped (%s); the requested grid starts from %s",
                        n, exc.reason, f"n={previous[0].scene.n}" if previous else "rest")
            levels.append((CoarseLevel(n, None, time.perf_counter() - started, exc.reason), None))
            break
        levels.append((CoarseLevel(n, report.iterations, report.wall_time, report.reason), report))
        projected = report.counters.projected_cells_last_iteration
        log.info("coarse level n=%d: %d iterations, %.2f s%s", n, report.iterations,
                 report.wall_time, f" ({projected} cells projected onto their bounds in "
                 "its last step: a first guess)" if projected else "")
        previous = (coarse, state)
    if previous is None:
        return None, levels
    return interpolate_state(previous[0], previous[1], model), levels
