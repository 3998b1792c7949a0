"""One entry point: solve a scene and return its Dataset."""

from __future__ import annotations

import dataclasses
import logging
import time

from .coupled import solve_steady_coupled
from .convergence import SolverDivergedError, SolverNotConvergedError, Tolerances
from .model import Model
from .results import state_dataset
from .scene import Scene
from .sequencing import coarse_levels, interpolate_state
from .simple import solve_steady_simple

__all__ = ["solve", "solve_steady"]

log = logging.getLogger("fipymodel")


def _tolerances(scene: Scene) -> Tolerances:
    t = scene.tolerance
    return Tolerances(momentum=t, continuity=t, microinertia=t,
                      max_iterations=scene.max_iterations)


#: a coarse level only makes a first guess: it is solved to at least this
#: tolerance, so a tolerance below round-off stops on the requested grid
COARSE_TOLERANCE = 1e-12
#: reasons a pseudo-transient start cannot cure: a broken law stays broken,
#: and a solution outside the bounds stays outside
NOT_RETRIED = ("diverged-law", "diverged-bounds")
#: counters of events summed over the coarse levels and the requested grid
COUNTERS = ("damped_steps", "gmres_fallbacks", "nonfinite_trial_steps", "projected_cells_total")


def solve_steady(model: Model, state=None, progress=None, sequencing: bool | None = None):
    """Steady state of ``model`` by the scene's solver: (state, info).

    With ``sequencing`` (default: the scene's ``grid_sequencing``) and no
    first guess, the coupled solver starts from the solution on coarser
    grids (``sequencing.coarse_levels``), interpolated.  A cold start that
    diverges is retried from a pseudo-transient start (``continuation``)
    unless its reason is ``max-iterations``, ``stagnated``, ``diverged-law`` or
    ``diverged-bounds``.
    """
    scene = model.scene
    tol = _tolerances(scene)
    sequencing = scene.grid_sequencing if sequencing is None else sequencing
    if scene.solver == "coupled":
        coarse_info, coarse_failures = [], []
        cold = state is None
        try:
            if cold and sequencing:
                state, coarse_info, coarse_failures = _coarse_start(model, tol)
            state, info = solve_steady_coupled(model, state, tolerances=tol,
                                               progress=progress,
                                               linear_backend=scene.linear_solver,
                                               compact=compact_jacobian(model))
        except SolverDivergedError as exc:
            if (not (cold and scene.continuation) or isinstance(exc, SolverNotConvergedError)
                    or exc.reason in NOT_RETRIED):
                raise
            log.warning("Newton from a cold start stopped (%s); retrying from a "
                        "pseudo-transient start", exc.reason)
            state, info = _continuation_solve(model, tol, progress, first_failure=exc)
            coarse_info = []
        if coarse_failures:
            info["coarse_failures"] = len(coarse_failures)
            info["wall_time_s"] += sum(seconds for _, seconds in coarse_failures)
        if coarse_info:
            info["coarse_levels"] = [c["n"] for c in coarse_info]
            info["coarse_iterations"] = [c["iterations"] for c in coarse_info]
            extra = sum(c["wall_time_s"] for c in coarse_info)
            info["time_coarse_levels_s"] = extra
            info["wall_time_s"] += extra
            for key in COUNTERS:
                info[key] += sum(c[key] for c in coarse_info)
        return state, info
    return solve_steady_simple(model, state, tolerances=tol, variant=scene.solver,
                               relax_velocity=scene.relax_velocity,
                               relax_pressure=scene.relax_pressure, progress=progress)


#: flow unknowns (3 x cells) above which ``jacobian="auto"`` is compact: at
#: n = 400 (436,000 unknowns) the full Jacobian's factors need 1.8 GB and the
#: run peaks at 4.0 GB (84 s); the compact one needs 1.3 GB (see README)
AUTO_COMPACT_SIZE = 300_000


def compact_jacobian(model: Model) -> bool:
    """Whether the scene's ``jacobian`` setting asks for the compact Jacobian."""
    choice = model.scene.jacobian
    if choice == "auto":
        return 3 * model.grid.number_of_cells > AUTO_COMPACT_SIZE
    return choice == "compact"


def _continuation_solve(model: Model, tol: Tolerances, progress, first_failure):
    """Newton from the end of a pseudo-transient march (continuation.py)."""
    from .continuation import pseudo_transient_start
    start, pt = pseudo_transient_start(model, linear_backend=model.scene.linear_solver)
    state, info = solve_steady_coupled(model, start, tolerances=tol, progress=progress,
                                       linear_backend=model.scene.linear_solver,
                                       compact=compact_jacobian(model))
    info.update(pt)
    info["cold_start_failure"] = first_failure.reason
    info["wall_time_s"] += pt["time_continuation_s"]
    return state, info


def _coarse_start(model: Model, tol: Tolerances):
    """Solve on the coarse levels, coarsest first; the interpolated first guess."""
    levels = coarse_levels(model.scene)
    tol = dataclasses.replace(tol, **{k: max(getattr(tol, k), COARSE_TOLERANCE)
                                      for k in ("momentum", "continuity", "microinertia")})
    state, previous, infos, failures = None, None, [], []
    for n in levels:
        coarse = model.at_resolution(n)
        if coarse is None:
            return None, [], []
        if previous is not None:
            state = interpolate_state(previous[0], previous[1], coarse)
        started = time.perf_counter()
        try:
            state, info = solve_steady_coupled(coarse, state, tolerances=tol,
                                               linear_backend=model.scene.linear_solver,
                                               compact=compact_jacobian(coarse))
        except SolverDivergedError as exc:
            # a first guess is only a help: start from the last good level (or cold)
            log.warning("coarse level n=%d stopped (%s); the requested grid starts from %s",
                        n, exc.reason, f"n={previous[0].scene.n}" if previous else "rest")
            failures.append((n, time.perf_counter() - started))
            break
        info["n"] = n
        infos.append(info)
        log.info("coarse level n=%d: %d iterations, %.2f s", n, info["iterations"],
                 info["wall_time_s"])
        previous = (coarse, state)
    if previous is None:
        return None, [], failures
    return interpolate_state(previous[0], previous[1], model), infos, failures


def solve(scene: Scene, *, progress: bool = False):
    """Solve ``scene`` (steady or transient) and return an ``xarray.Dataset``.

    Raises :class:`~fipymodel.convergence.SolverDivergedError` (with the
    reason, iteration, residuals and a hint) instead of returning a wrong field.
    """
    model = Model(scene)
    bar = _progress_bar(scene) if progress else None
    try:
        if scene.transient:
            from .transient import march
            return march(model, progress=bar)
        state, info = solve_steady(model, progress=bar)
        return state_dataset(model, state, info)
    finally:
        if bar is not None:
            bar.close()


class _progress_bar:
    """A tqdm bar over iterations showing the worst residual."""

    def __init__(self, scene: Scene):
        from tqdm.auto import tqdm
        total = None if scene.transient else scene.max_iterations
        unit = "step" if scene.transient else "it"
        self.bar = tqdm(total=total, desc=f"{scene.name} n={scene.n}", unit=unit, leave=False)

    def __call__(self, iteration, residuals):
        self.bar.update(1)
        residuals = dict(residuals)
        t = residuals.pop("t", None)
        post = {"worst": f"{max(residuals.values()):.1e}"} if residuals else {}
        if t is not None:
            post = {"t": f"{t:.4g}", **post}
        self.bar.set_postfix(post)

    def close(self):
        self.bar.close()
