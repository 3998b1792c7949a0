"""One entry point: solve a scene and return its Dataset.

The scene's numerics become the solvers' settings here (the solvers never
read a scene); ``output.dataset`` turns the solvers' reports into Datasets.
"""

from __future__ import annotations

import os

from fipymodel.model import Model
from fipymodel.output.checkpoint import (ResultFile, checkpoint_dataset, checkpoint_from_result,
                                         refuse_partial, resumable_result)
from fipymodel.output.dataset import SnapshotDatasets, state_dataset
from fipymodel.output.progress import Progress
from fipymodel.output.storage import check_output_path
from fipymodel.scenes.parameters import ParameterError
from fipymodel.scenes.scene import Scene, scene as make_scene
from fipymodel.solvers.convergence import Tolerances
from fipymodel.solvers.steady import SteadyStrategy, solve_steady as solve_with
from fipymodel.solvers.transient import march

__all__ = ["solve", "solve_steady", "snapshot_times", "steady_strategy"]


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


def solve(scene: Scene | str, *, progress: bool = False, extra_balances=(), history: str | None = None,
          out: str | os.PathLike | ResultFile | None = None, resume: bool = False):
    """Solve ``scene`` (steady or transient) and return its result as an ``xarray.Dataset``.

    Parameters
    ----------
    scene : fipymodel.Scene or str
        What to solve (``fm.scene("paper", n=100)``, ``fm.Scene(...)``, a scene file
        through ``fm.scene_from_toml``, or a built-in scene's name: ``"paper"``).
    progress : bool
        Show a progress bar (iterations or time steps, worst residual).
    extra_balances : sequence of fipymodel.Balance
        Balances written outside the package, solved coupled with the others.
    history : str, optional
        What made the result, for its ``history`` attribute (default: this call).
    out : path or fipymodel.output.checkpoint.ResultFile, optional
        Also write the result to this netCDF file (replaced atomically).  A
        transient replaces it after every snapshot by the result so far, which
        ``fm.open_result`` reads and the plots draw: ``complete = 0`` until the
        last snapshot, and what resuming needs (``resume_*``).
    resume : bool
        Continue the partial transient in ``out`` from its last snapshot, with
        the steps an uninterrupted run takes (its scene must equal ``scene``:
        ParameterError naming the parameters otherwise, or for a steady scene
        or a missing file).  A complete ``out`` is returned without solving.

    Returns
    -------
    xarray.Dataset
        Dimensions ``(y, x)`` (cell centres; NaN outside the medium), ``time``
        for a transient, and the face dimensions ``inlet_face``, ``outlet_face``,
        ``wall_face``.  Every variable has ``long_name`` and ``units``.

        Fields (y, x): ``vx``, ``vy``, ``p``, ``eta``, ``half_vorticity``, ``mask``
        (flags ``outside_medium inside_medium``); ``J`` with grinding,
        ``omega`` with the spin balance, ``T`` and ``Phi`` with the energy
        balance, ``rho`` and ``div_v`` for a compressible medium, and each extra
        balance's unknowns.

        Faces: ``inlet_flux`` and ``outlet_flux`` (volume fluxes into and out of
        the medium; coordinates ``inlet_x``, ``outlet_x``), ``wall_p``,
        ``wall_traction_x``, ``wall_traction_y``, ``wall_shear_stress``,
        ``wall_length``, ``wall_normal_x``, ``wall_normal_y`` (coordinates
        ``wall_x``, ``wall_y``); a compressible medium's ``inlet_mass_flux`` and
        ``outlet_mass_flux``.  :func:`fipymodel.outlet`, :func:`fipymodel.wall`
        and :func:`fipymodel.balance` reduce them to the reported numbers.

        Transients also: ``snapshot_reason``, ``worst_residual``,
        ``steps_taken``, ``newton_iterations``, ``time_error_estimate``,
        ``steps_rejected`` along ``time``; a partial result file (``out``)
        ``resume_face_flux`` (time, face), ``resume_wall_time`` and
        ``resume_residual_<equation>`` along ``time``, ``resume_previous_<field>``
        (with ``time_tolerance``).

        Coordinates ``x``, ``y`` (and ``time``, non-dimensional: no CF time
        axis).  Every scene parameter with one number or text value is also a
        0-d variable of its name, so that results combine along a new dimension
        (``xr.open_mfdataset(files, combine="nested", concat_dim="case")``).
        A declared field's unknown is a field too, with ``min_<name>``,
        ``max_<name>``, ``outlet_mean_<name>`` (and ``fraction_<name>_outside``
        with bounds) among the attributes.

        Attributes: every scene parameter by name (``mask`` as
        ``mask_parameter``; ``name``, ``description``, ``J_field``,
        ``dimensional``, ``user_parameters``, ``fields``: the declared fields as
        JSON), ``scene`` (the scene file that re-runs it) and
        ``pressure_reference`` (what fixes the pressure); a dimensional
        scene's ``scale_*`` (SI scales, ``fm.to_si``).  The solver's report: ``reason``, ``converged``,
        ``iterations``, ``residual_<balance>``, ``wall_time_s``, ``time_*_s``,
        ``solver_path``, ``linear_*``, events (``damped_steps``,
        ``direct_solves``, ``gmres_fallbacks``, ``segregated_steps``, ``nonfinite_trial_steps``,
        ``projected_cells_last_iteration``, ``projected_cells_total``),
        ``coarse_*``, ``continuation_*``, ``steady_branch`` and
        ``heating_continuation_*`` (thermal scenes); a transient's ``steps``,
        ``rejected_steps``, ``largest_dt``, ``initial_state``,
        ``relative_change_last_snapshots``,
        ``relative_change_times``, ``snapshots_done``, ``snapshots_planned``,
        ``complete`` (0 in a partial file), ``next_dt`` (the step controller's
        next step); a partial file also ``resume_linear_factor_time_s``,
        ``resume_linear_solve_time_s``, ``resume_last_step``, ``resume_pace_steps`` and
        ``resume_pace_time``.  Headline numbers: ``inflow_rate``,
        ``outflow_rate``, ``mass_balance_error``, ``outlet_mean_J``,
        ``wall_force_x``, ``wall_force_y``, ``max_p``, ``min_p``,
        ``max_abs_vx``, ``max_abs_vy``, ``fraction_p_negative``; with J
        ``min_J``, ``max_J``, ``J_lower_bound``, ``fraction_J_outside``; with
        temperature ``outlet_mean_T``, ``max_T``, ``dissipated_power``; for a
        compressible medium ``mass_inflow_rate``, ``mass_outflow_rate``,
        ``inlet_density``, ``outlet_density``, ``compaction``.  The
        grid: ``h``, ``number_of_cells``, ``outlet_width_represented``,
        ``outlet_width_error``, ``channel_width_represented``, ``grid_note``;
        ``balances``, ``transported`` (the fields the flow carries out).  CF
        provenance: ``title``, ``history``, ``date_created``, ``source``,
        ``references``, ``Conventions``, ``format_version``,
        ``fipymodel_version``, ``fipy_version``.

    Raises
    ------
    fipymodel.SolverDivergedError
        With the reason, iteration, residuals and a hint, instead of returning a
        wrong field (``SolverNotConvergedError``, ``SolverStagnatedError`` and a
        thermal scene's ``NoSteadyStateError`` are kinds of it).
    fipymodel.ParameterError, fipymodel.GeometryError
        A scene that cannot be built.
    """
    scene = _as_scene(scene)
    target = out if isinstance(out, ResultFile) or out is None else ResultFile(out)
    if target is not None:
        check_output_path(target.path, "out")           # before solving, not after
        if not resume:
            refuse_partial(target.path, "out")          # a partial transient is kept
    earlier = None
    if resume:
        if target is None:
            raise ParameterError("resume=True needs out: the partial result file to continue")
        earlier = resumable_result(target.path, scene)
        if earlier.attrs.get("complete", 1):
            return earlier
    model = Model(scene, extra_balances=list(extra_balances))
    bar = (Progress(scene.name, scene.n, t_end=scene.t_end if scene.transient else None)
           if progress else None)
    try:
        if scene.transient:
            return _march(model, bar, history, target, earlier)
        state, report = solve_steady(model, progress=bar)
        ds = state_dataset(model, state, report, history)
    finally:
        if bar is not None:
            bar.close()
    if target is not None:
        target.write(ds)
    return ds


def snapshot_times(scene: Scene) -> list[float]:
    """The times a transient keeps: its ``snapshots``, then ``t_end`` if later."""
    times = list(scene.snapshots) or [scene.t_end]
    return times + [scene.t_end] if times[-1] < scene.t_end else times


def _march(model: Model, bar, history, target: ResultFile | None, earlier):
    """The transient's Dataset, written to ``target`` after every snapshot;
    continuing the partial result ``earlier`` when given."""
    scene, times = model.scene, snapshot_times(model.scene)
    start = None if earlier is None else checkpoint_from_result(earlier, model, times)
    before = None if earlier is None else earlier.attrs["history"]
    last, made = {}, SnapshotDatasets()      # each snapshot's Dataset made once

    def snapshot(checkpoint):
        last["checkpoint"], last["dataset"] = checkpoint, None
        if target is not None:
            last["dataset"] = checkpoint_dataset(model, checkpoint, history, before, made)
            target.write(last["dataset"])

    march(model, times=times, dt=scene.dt, dt_max=scene.dt_max, adaptive_dt=scene.adaptive_dt,
          tolerance=scene.tolerance, initial=scene.initial, linear_backend=scene.linear_solver,
          progress=bar, on_snapshot=snapshot, resume=start, max_steps=scene.max_steps)
    if last["dataset"] is None:
        last["dataset"] = checkpoint_dataset(model, last["checkpoint"], history, before, made)
    return last["dataset"]


def _as_scene(scene) -> Scene:
    """``scene``, or the built-in scene of that name; TypeError for anything else."""
    if isinstance(scene, str):
        return make_scene(scene)
    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be a fipymodel.Scene or a built-in scene's name, got "
                        f"{type(scene).__name__} {scene!r:.60}: e.g. fm.solve(fm.scene('paper'))")
    return scene
