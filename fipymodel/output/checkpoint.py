"""A transient's result file, written as its snapshots complete and read back to resume it.

After each snapshot the file is replaced atomically (``storage.write_netcdf``)
by a transient Dataset of the snapshots done so far: ``complete = 0``,
``snapshots_done`` of ``snapshots_planned``, the step controller's
``next_dt``, and what continuing the march exactly needs besides the fields
(each written in float64, so the cells inside the mask read back exact):

``resume_face_flux`` (time, face)
    each snapshot's face fluxes: the first momentum assembly of the next step
    convects with the old state's fluxes (``FlowBalance.linearize``), which
    are not a function of the fields alone (Rhie-Chow, with the last step's dt).
``resume_residual_<equation>``, ``resume_wall_time`` (time)
    each snapshot's final residuals and wall time (its ``SnapshotRecord``).
``resume_linear_factor_time_s``, ``resume_linear_solve_time_s``
    the linear solver's time so far.
``resume_previous_<field>`` (y, x), ``resume_last_step``
    the fields one step before the last snapshot and that step's dt: the
    history of ``time_tolerance``'s local-error estimate.
``resume_pace_steps``, ``resume_pace_time``
    the step count and time where the march's current pace window began
    (``StepLog.slow_pace``).

The last write (``complete = 1``) leaves these out: a complete file is the
plain result.  :func:`resumable_result` checks that a file can continue a
scene; :func:`checkpoint_from_result` rebuilds the march's
:class:`~fipymodel.solvers.transient.Checkpoint` from it;
:func:`refuse_partial` keeps a run without resume from replacing a partial
file (its snapshots would be lost).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import xarray as xr

from fipymodel.balances.base import State
from fipymodel.output.dataset import SnapshotDatasets, transient_dataset
from fipymodel.output.selection import read_result
from fipymodel.output.storage import write_netcdf, write_netcdf_new
from fipymodel.scenes.files import scene_attribute, scene_from_attrs
from fipymodel.scenes.parameters import ParameterError
from fipymodel.solvers.report import (LinearStats, SnapshotRecord, TransientReport,
                                      attempts_from_text)
from fipymodel.solvers.transient import Checkpoint, StepLog

__all__ = ["ResultFile", "checkpoint_dataset", "checkpoint_from_result", "refuse_partial",
           "resumable_result", "scene_differences"]

RESIDUAL = "resume_residual_"
#: the fields one step before the last snapshot (``Checkpoint.previous``)
PREVIOUS = "resume_previous_"


class ResultFile:
    """Where a result goes: replaced atomically at each write; ``new=True`` never
    replaces a file (the first write takes the first free name, ``STEM-1.nc``, ...)."""

    def __init__(self, path: str | os.PathLike, *, new: bool = False):
        self.path, self.new = Path(path), new

    def write(self, ds: xr.Dataset) -> Path:
        """Write ``ds`` (atomically) and return the path written."""
        if self.new:
            self.path, self.new = write_netcdf_new(ds, self.path), False
        else:
            write_netcdf(ds, self.path)
        return self.path


def checkpoint_dataset(model, checkpoint: Checkpoint, history: str | None = None,
                       earlier_history: str | None = None,
                       snapshots: SnapshotDatasets | None = None) -> xr.Dataset:
    """The result so far (see the module docstring); ``earlier_history``: the
    ``history`` of the file a resumed run continues, kept before its own line;
    ``snapshots``: the march's snapshot Datasets made so far (each made once)."""
    ds = transient_dataset(model, checkpoint.states, checkpoint.report, history,
                           planned=len(checkpoint.times), next_dt=checkpoint.dt,
                           snapshots=snapshots)
    if earlier_history:
        ds.attrs["history"] = f"{earlier_history}\n{ds.attrs['history']}"
    if checkpoint.complete:
        return ds
    records = checkpoint.report.snapshots
    resume = {}                               # added in one update: one merge
    resume["resume_face_flux"] = (
        ("time", "face"), np.stack([s.flux for s in checkpoint.states]),
        {"long_name": "volume flux through each mesh face", "units": "1",
         "description": "volume flux through each mesh face (to resume the march)"})
    resume["resume_wall_time"] = ("time", np.array([r.wall_time for r in records]),
                                  {"long_name": "wall time up to this snapshot", "units": "s"})
    for name in records[-1].residuals:
        resume[RESIDUAL + name] = (
            "time", np.array([r.residuals.get(name, np.nan) for r in records]),
            {"long_name": f"final scale-free {name} residual", "units": "1",
             "description": f"final scale-free {name} residual of the step reaching this "
                            "snapshot"})
    if checkpoint.previous is not None:       # the local-error estimate's history
        for name, values in checkpoint.previous.items():
            resume[PREVIOUS + name] = (("y", "x"), model.grid.to_full(values),
                                       {"long_name": f"{name} one step before the last snapshot",
                                        "units": ds[name].attrs.get("units", "1")})
    ds.update(resume)
    lin = checkpoint.report.linear
    ds.attrs.update({"resume_linear_factor_time_s": lin.factor_time,
                     "resume_linear_solve_time_s": lin.solve_time,
                     "resume_last_step": checkpoint.last_step,
                     "resume_pace_steps": checkpoint.log.pace_steps,
                     "resume_pace_time": checkpoint.log.pace_time})
    return ds


def _same(a, b) -> bool:
    try:
        return bool(np.array_equal(np.asarray(a), np.asarray(b)))
    except (TypeError, ValueError):
        return a == b


def scene_differences(scene, attrs: dict) -> list[str]:
    """The parameters (``name: file value, requested value``) in which the scene
    stored in a result's ``attrs`` differs from ``scene`` (``description`` aside)."""
    if attrs.get("scene") == scene_attribute(scene):
        return []
    stored = scene_from_attrs(attrs).parameters()
    return [f"{k}: file {stored.get(k)!r}, requested {v!r}"
            for k, v in scene.parameters().items()
            if k != "description" and not _same(stored.get(k), v)]


def resumable_result(path: str | os.PathLike, scene) -> xr.Dataset:
    """The result in ``path`` (loaded) if a run of ``scene`` may resume from it,
    else ParameterError saying why: a steady scene, a missing file, another scene."""
    if not scene.transient:
        raise ParameterError(f"cannot resume scene {scene.name!r}: it is steady "
                             "(transient=false); only a transient resumes from its last snapshot")
    if not Path(path).exists():
        raise ParameterError(f"cannot resume from {str(path)!r}: it does not exist; start the "
                             "run without --resume (resume=False)")
    ds = read_result(path)
    try:
        differences = scene_differences(scene, ds.attrs)
    except ParameterError as exc:            # a scene made with Python callables
        raise ParameterError(f"cannot resume from {str(path)!r}: its scene cannot be compared "
                             f"with the requested one: {exc}") from None
    if differences:
        raise ParameterError(f"cannot resume from {str(path)!r}: its scene differs from the "
                             f"requested one in {'; '.join(differences)}")
    if "time" not in ds.dims:
        raise ParameterError(f"cannot resume from {str(path)!r}: it is a steady result")
    if not int(ds.attrs.get("complete", 1)) and "resume_face_flux" not in ds:
        raise ParameterError(f"cannot resume from {str(path)!r}: it is partial but has no "
                             "resume_face_flux (not written by fipymodel's snapshot writer)")
    return ds


def refuse_partial(path: str | os.PathLike, what: str = "--out") -> None:
    """ParameterError if ``path`` holds a partial transient of fipymodel (``complete = 0``:
    a run killed or stopped before its last snapshot), which a new run would replace;
    any other file (a complete result, a file that is not netCDF) passes."""
    path = Path(path)
    if not path.is_file():
        return
    try:
        with xr.open_dataset(path) as ds:
            attrs = dict(ds.attrs)
    except Exception:               # not netCDF (xarray raises many kinds): nothing to resume
        return
    try:
        partial = "fipymodel_version" in attrs and not int(attrs.get("complete", 1))
    except (TypeError, ValueError):
        return
    if partial:
        done = (f"{attrs.get('snapshots_done', '?')} of {attrs.get('snapshots_planned', '?')} "
                "snapshots")
        resume = "--resume" if what.startswith("--") else "resume=True"
        raise ParameterError(f"{what} {str(path)!r} holds a partial transient ({done}: a run "
                             f"killed or stopped early); add {resume} to continue it, or "
                             f"choose another {what}, or delete it")


def checkpoint_from_result(ds: xr.Dataset, model, times: list[float]) -> Checkpoint:
    """The march's Checkpoint at the last snapshot of a partial result ``ds`` of ``model``."""
    a, grid = ds.attrs, model.grid
    template = model.initial_state(a["initial_state"])
    states = []
    for k in range(ds.sizes["time"]):
        fields = {name: ds[name].values[k].reshape(-1)[grid.cell_index].astype(values.dtype)
                  for name, values in template.fields.items()}
        states.append(State(fields, ds["resume_face_flux"].values[k].copy()))
    residual_names = [str(v)[len(RESIDUAL):] for v in ds.data_vars if str(v).startswith(RESIDUAL)]
    records = [SnapshotRecord(float(ds["time"].values[k]), str(ds["snapshot_reason"].values[k]),
                              float(ds["worst_residual"].values[k]),
                              int(ds["steps_taken"].values[k]),
                              int(ds["newton_iterations"].values[k]),
                              {n: float(ds[RESIDUAL + n].values[k]) for n in residual_names},
                              float(ds["resume_wall_time"].values[k]),
                              float(ds["time_error_estimate"].values[k]),
                              int(ds["steps_rejected"].values[k]))
               for k in range(ds.sizes["time"])]
    changed = a["relative_change_times"]
    report = TransientReport(
        solver=a["solver_path"], snapshots=records, steps=int(a["steps"]),
        largest_dt=float(a["largest_dt"]),
        relative_change_last_snapshots=float(a["relative_change_last_snapshots"]),
        relative_change_times=None if isinstance(changed, str) else tuple(map(float, changed)),
        initial_state=a["initial_state"],
        linear=LinearStats(backend=a["linear_backend"],
                           factorizations=int(a["linear_factorizations"]),
                           solves=int(a["linear_solves"]),
                           krylov_iterations=int(a["linear_krylov_iterations"]),
                           attempts=attempts_from_text(a.get("linear_attempts", "none")),
                           factor_time=float(a["resume_linear_factor_time_s"]),
                           solve_time=float(a["resume_linear_solve_time_s"])),
        wall_time=float(a["wall_time_s"]), rejected_steps=int(a["rejected_steps"]))
    last = records[-1]
    log = StepLog(tolerance=float(a["tolerance"]), steps=report.steps,
                  iterations=last.newton_iterations, largest_dt=report.largest_dt,
                  worst_residual=last.worst_residual, reason=last.reason,
                  rejected=last.steps_rejected, pace_steps=int(a["resume_pace_steps"]),
                  pace_time=float(a["resume_pace_time"]))
    previous = None
    if any(str(v).startswith(PREVIOUS) for v in ds.data_vars):
        previous = {name: ds[PREVIOUS + name].values.reshape(-1)[grid.cell_index]
                    .astype(values.dtype) for name, values in template.fields.items()
                    if PREVIOUS + name in ds}
    return Checkpoint(list(times), states, report, float(a["next_dt"]), log, previous,
                      float(a["resume_last_step"]))
