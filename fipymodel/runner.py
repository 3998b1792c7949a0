"""One entry point: solve a scene and return its Dataset.

The scene's numerics become the solvers' settings here (the solvers never
read a scene); ``output.dataset`` turns the solvers' reports into Datasets.
"""

from __future__ import annotations

from fipymodel.model import Model
from fipymodel.output.dataset import state_dataset, transient_dataset
from fipymodel.scenes.scene import Scene
from fipymodel.solvers.convergence import Tolerances
from fipymodel.solvers.steady import SteadyStrategy, solve_steady as solve_with
from fipymodel.solvers.transient import march

__all__ = ["solve", "solve_steady", "steady_strategy"]


def steady_strategy(scene: Scene, sequencing: bool | None = None) -> SteadyStrategy:
    """The steady solver settings of ``scene``."""
    return SteadyStrategy(
        solver=scene.solver,
        tolerances=Tolerances.uniform(scene.tolerance, scene.max_iterations),
        linear_backend=scene.linear_solver,
        grid_sequencing=scene.grid_sequencing if sequencing is None else sequencing,
        continuation=scene.continuation, relax_velocity=scene.relax_velocity,
        relax_pressure=scene.relax_pressure)


def solve_steady(model: Model, state=None, progress=None, sequencing: bool | None = None):
    """Steady state of ``model`` by its scene's solver: ``(state, report)``
    (see ``fipymodel.solvers.steady``)."""
    return solve_with(model, steady_strategy(model.scene, sequencing), state, progress)


def solve(scene: Scene, *, progress: bool = False, extra_balances=()):
    """Solve ``scene`` (steady or transient) and return an ``xarray.Dataset``.

    Raises :class:`~fipymodel.solvers.convergence.SolverDivergedError` (with the
    reason, iteration, residuals and a hint) instead of returning a wrong field.
    """
    model = Model(scene, extra_balances=list(extra_balances))
    bar = _ProgressBar(scene) if progress else None
    try:
        if scene.transient:
            times = list(scene.snapshots) or [scene.t_end]
            if times[-1] < scene.t_end:
                times.append(scene.t_end)
            states, report = march(model, times=times, dt=scene.dt, dt_max=scene.dt_max,
                                   adaptive_dt=scene.adaptive_dt, tolerance=scene.tolerance,
                                   initial=scene.initial, linear_backend=scene.linear_solver,
                                   progress=bar)
            return transient_dataset(model, states, report)
        state, report = solve_steady(model, progress=bar)
        return state_dataset(model, state, report)
    finally:
        if bar is not None:
            bar.close()


class _ProgressBar:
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
