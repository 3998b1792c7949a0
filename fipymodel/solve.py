"""One entry point: solve a scene and return its Dataset."""

from __future__ import annotations

import logging

from .coupled import solve_steady_coupled
from .convergence import Tolerances
from .model import Model
from .results import state_dataset
from .scene import Scene
from .simple import solve_steady_simple

__all__ = ["solve", "solve_steady"]

log = logging.getLogger("fipymodel")


def _tolerances(scene: Scene) -> Tolerances:
    t = scene.tolerance
    return Tolerances(momentum=t, continuity=t, microinertia=t,
                      max_iterations=scene.max_iterations)


def solve_steady(model: Model, state=None, progress=None):
    """Steady state of ``model`` by the scene's solver: (state, info)."""
    scene = model.scene
    tol = _tolerances(scene)
    if scene.solver == "coupled":
        return solve_steady_coupled(model, state, tolerances=tol, progress=progress)
    return solve_steady_simple(model, state, tolerances=tol, variant=scene.solver,
                               relax_velocity=scene.relax_velocity,
                               relax_pressure=scene.relax_pressure, progress=progress)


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
        self.bar = tqdm(total=total, desc=f"{scene.name} n={scene.n}", unit="it", leave=False)

    def __call__(self, iteration, residuals):
        self.bar.update(1)
        self.bar.set_postfix(worst=f"{max(residuals.values()):.1e}")

    def close(self):
        self.bar.close()
