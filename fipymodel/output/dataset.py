"""Results as self-describing xarray Datasets on the full rectangle.

Dims ``("y", "x")`` (plus ``time``, non-dimensional, for transients), NaN
outside the medium, a ``mask`` variable, a short ``long_name`` (a longer
explanation in ``description``) and ``units`` on every numeric variable (from
the balances' declared unknowns), every scene parameter with one number or
text value also as a 0-d variable of its name (so that results combined along
a new dimension keep each run's value), a dimensional scene's SI scales
(``scale_*`` attributes, see :func:`scale_attrs`), and attributes holding
every scene parameter by its name and the solver's report: reason, iterations, final residuals,
time by phase, linear-solver work, counters, coarse levels, continuation,
effective relaxation, and the fipymodel and FiPy versions.  This module is
the one place that turns (model, state, report) into a Dataset.
"""

from __future__ import annotations

import json

import numpy as np
import xarray as xr

from fipymodel.output.derived import boundary_variables, headline_numbers
from fipymodel.output.provenance import (call_history, global_attrs, short_name,
                                        without_coordinate_fill)
from fipymodel.scenes.files import RENAMED_ATTRS, scene_attribute
from fipymodel.scenes.parameters import PARAMETERS
from fipymodel.solvers.report import SolveReport, TransientReport

__all__ = ["state_dataset", "transient_dataset", "FIELD_META", "SCALE_ATTRS", "SnapshotDatasets",
           "diagnostics", "parameter_variables", "report_attrs", "scale_attrs", "with_parameters"]

#: the flow's unknowns (every other unknown is carried by the flow)
FLOW_UNKNOWNS = ("vx", "vy", "p")
#: long name and units of the derived fields (the unknowns' come from their balance)
FIELD_META = {
    "vx": ("horizontal velocity", "1"),
    "vy": ("vertical velocity", "1"),
    "p": ("pressure", "1"),
    "J": ("microinertia", "1"),
    "eta": ("viscosity", "1"),
    "half_vorticity": ("half the vorticity, curl(v)/2 (compare with omega)", "1"),
}


def _attr(value):
    """netCDF-safe attribute value."""
    if isinstance(value, bool):
        return int(value)
    if value is None:
        return "none"
    if isinstance(value, (tuple, list)) and value and all(isinstance(v, str) for v in value):
        return json.dumps(list(value))                     # expression texts
    if isinstance(value, (tuple, list)):
        return np.asarray(value, dtype=float) if value else "none"
    if isinstance(value, (int, float, str, np.integer, np.floating, np.ndarray)):
        return value
    return str(value)


def diagnostics(model, state) -> dict:
    """Numbers every result reports: flow rates and extremes, then each balance's
    own (:meth:`~fipymodel.Balance.diagnostics`: bound violations, outlet means)."""
    inflow, outflow = model.disc.boundary_flow_rates(state.flux)
    vx, vy, p = state["vx"], state["vy"], state["p"]
    out = {"inflow_rate": inflow, "outflow_rate": outflow,
           "mass_balance_error": abs(inflow - outflow) / max(abs(inflow), abs(outflow), 1e-300),
           "max_abs_vy": float(np.max(np.abs(vy))), "max_abs_vx": float(np.max(np.abs(vx))),
           "max_p": float(np.max(p)), "min_p": float(np.min(p)),
           "fraction_p_negative": float(np.mean(p < 0))}
    for balance in model.balances:
        out.update(balance.diagnostics(state))
    return out


def report_attrs(report: SolveReport) -> dict:
    """The report of a steady solve as netCDF attributes (nothing dropped)."""
    t, lin, c = report.timings, report.linear, report.counters
    attrs = {"reason": report.reason, "converged": int(report.converged),
             "iterations": int(report.iterations), "wall_time_s": float(t.total),
             "solver_path": report.solver,
             **{f"residual_{k}": float(v) for k, v in report.residuals.items()},
             "time_assembly_s": t.assembly, "time_linear_s": t.linear,
             **{f"time_{name}_s": seconds for name, seconds in t.balances.items()},
             "time_other_s": t.other, "linear_backend": lin.backend,
             "linear_factorizations": lin.factorizations, "linear_solves": lin.solves,
             "linear_krylov_iterations": lin.krylov_iterations,
             "linear_attempts": lin.attempts_text(),
             "damped_steps": c.damped_steps, "direct_solves": c.direct_solves,
             "gmres_fallbacks": c.gmres_fallbacks, "segregated_steps": c.segregated_steps,
             "nonfinite_trial_steps": c.nonfinite_trial_steps,
             "projected_cells_last_iteration": c.projected_cells_last_iteration,
             "projected_cells_total": c.projected_cells_total}
    attrs.update({f"effective_relax_{k}": float(v) for k, v in report.relaxation.items()})
    done = [level for level in report.coarse_levels if level.iterations is not None]
    failed = [level for level in report.coarse_levels if level.iterations is None]
    if done:
        attrs["coarse_levels"] = np.asarray([level.n for level in done], dtype=np.int32)
        attrs["coarse_iterations"] = np.asarray([level.iterations for level in done],
                                                dtype=np.int32)
    if report.coarse_levels:
        attrs["time_coarse_levels_s"] = t.coarse_levels
    if failed:
        attrs["coarse_failures"] = len(failed)
        attrs["coarse_failure_reasons"] = ", ".join(f"n={lv.n}: {lv.reason}" for lv in failed)
    if report.thermal_branch:
        attrs["steady_branch"] = report.thermal_branch
    if report.heating_continuation:
        attrs.update({f"heating_continuation_{k}": v
                      for k, v in report.heating_continuation.items()})
    pt = report.continuation
    if pt is not None:
        attrs.update({"continuation_steps": pt.steps, "continuation_failed_steps": pt.failed_steps,
                      "continuation_nonfinite_steps": pt.nonfinite_steps,
                      "continuation_settled": int(pt.settled), "continuation_time": pt.time,
                      "continuation_last_change": pt.last_change,
                      "time_continuation_s": t.continuation,
                      "cold_start_failure": pt.cold_start_failure})
    return attrs


def _fields(model, state) -> dict:
    meta = dict(FIELD_META)
    meta.update({u.name: (u.long_name, u.units) for u in model.unknowns})
    names = [u.name for u in model.unknowns] + [n for n in model.given if n not in state.fields]
    names += [n for n in state.fields if n not in names]
    fields = {name: state[name] for name in names}
    fields["eta"] = model.eta_cell(state)
    fields["half_vorticity"] = model.disc.half_vorticity(state)
    for balance in model.balances:
        for name, (values, long_name, units) in balance.derived_fields(state).items():
            fields[name], meta[name] = values, (long_name, units)
    return {name: (("y", "x"), model.grid.to_full(values),
                   {"long_name": meta.get(name, (name, "1"))[0],
                    "units": meta.get(name, (name, "1"))[1]})
            for name, values in fields.items()}


def _dataset(model, state, solver_attrs: dict, history: str | None = None) -> xr.Dataset:
    grid = model.grid
    data = _fields(model, state)
    data["mask"] = (("y", "x"), grid.mask.astype(np.int8),
                    {"long_name": "where the medium is", "units": "1",
                     "flag_values": np.array([0, 1], dtype=np.int8),
                     "flag_meanings": "outside_medium inside_medium"})
    x_meta = ({"long_name": "radius", "units": "1",
               "description": "r / H of the cell centre (the half section, 0 on the axis)"}
              if grid.axisymmetric else
              {"long_name": "horizontal position", "units": "1",
               "description": "x / H of the cell centre (0 on the axis)"})
    coords = {"x": ("x", grid.x, x_meta),
              "y": ("y", grid.y, {"long_name": "height", "units": "1",
                                  "description": "y / H of the cell centre (0 at the outlet)"})}
    faces, face_coords = boundary_variables(model, state)
    data.update(faces)
    coords.update(face_coords)
    sc = model.scene
    attrs = global_attrs(f"fipymodel scene {sc.name}: {sc.description}",
                         history or call_history(sc))
    attrs.update({RENAMED_ATTRS.get(k, k): _attr(v) for k, v in sc.parameters().items()})
    attrs["scene"] = scene_attribute(sc)          # the scene file that re-runs this
    attrs["pressure_reference"] = ("its zero mean over the medium (a closed domain)"
                                   if model.disc.closed else "the open cuts' pressures")
    attrs.update(scale_attrs(sc))
    attrs.update({k: _attr(v) for k, v in solver_attrs.items()})
    attrs.update({k: _attr(v) for k, v in diagnostics(model, state).items()})
    attrs.update({"h": grid.h, "number_of_cells": grid.number_of_cells,
                  **grid.representation_attrs(),       # outlet_width_represented, grid_note
                  "balances": ", ".join(b.name for b in model.balances),
                  "transported": ", ".join(u.name for u in model.unknowns
                                           if u.name not in FLOW_UNKNOWNS)})
    ds = xr.Dataset(data, coords=coords, attrs=attrs)
    ds.attrs.update(headline_numbers(ds))
    return without_coordinate_fill(ds)


#: attribute -> key of ``scenes.dimensional.scales``: a dimensional scene's SI scales
SCALE_ATTRS = {"scale_length_m": "length_m", "scale_velocity_m_s": "velocity_m_s",
               "scale_pressure_Pa": "pressure_Pa", "scale_time_s": "time_s",
               "scale_viscosity_Pa_s": "viscosity_Pa_s",
               "scale_hydrostatic_pressure_Pa": "hydrostatic_pressure_Pa"}


def scale_attrs(scene) -> dict:
    """The SI scales of a scene made from dimensional inputs (``scale_length_m``,
    ``scale_velocity_m_s``, ``scale_pressure_Pa``, ``scale_time_s``,
    ``scale_viscosity_Pa_s``, ``scale_hydrostatic_pressure_Pa``); none for a
    non-dimensional scene.  ``fm.to_si`` multiplies the fields by them."""
    if not scene.dimensional:
        return {}
    from fipymodel.scenes.dimensional import scales
    found = scales(dict(scene.dimensional))
    return {attr: float(found[key]) for attr, key in SCALE_ATTRS.items()}


def _parameter_long_name(name: str, doc: str) -> str:
    short = short_name(doc) if doc else ""
    return short if short and len(short.split()) > 1 else f"scene parameter {name}"


def parameter_variables(scene) -> dict:
    """Every scene parameter with one number or one text value as a 0-d variable
    (``lam``, ``alpha``, ``viscosity``, ...), so that results combined along a new
    dimension (``xr.open_mfdataset(files, combine="nested", concat_dim="case")``)
    keep each run's value, which the attributes of the same names cannot (the
    combined attributes are the first file's).  A bool is stored as a bool; text
    as a char array; a value that is none, a list or a table stays an attribute
    only (``snapshots``, ``wall_angle`` when not given, ``shape``, ...)."""
    out = {}
    for name, value in scene.parameters().items():
        if name in ("name", "description") or name not in PARAMETERS:
            continue
        if isinstance(value, (bool, np.bool_)):
            array = np.asarray(bool(value))
        elif isinstance(value, (int, np.integer)):
            array = np.asarray(value, dtype=np.int32)       # CF-1.8: no 64-bit integers
        elif isinstance(value, (float, np.floating)):
            array = np.asarray(value, dtype=float)
        elif isinstance(value, str):
            array = np.asarray(value, dtype=object)         # as read back from the file
        else:
            continue
        parameter = PARAMETERS[name]
        attrs = {"long_name": _parameter_long_name(name, parameter.doc or ""),
                 "description": f"scene parameter {name}: {parameter.doc or name} (also the "
                                f"attribute {RENAMED_ATTRS.get(name, name)})"}
        if array.dtype.kind in "fiu":
            attrs["units"] = parameter.unit or "1"
        out[RENAMED_ATTRS.get(name, name)] = ((), array, attrs)
    return out


def with_parameters(ds: xr.Dataset, scene) -> xr.Dataset:
    """``ds`` with the scene parameters as 0-d variables (:func:`parameter_variables`),
    added in one update (one merge, not one per parameter)."""
    ds.update({name: xr.Variable(dims, values, attrs,
                                 encoding={"dtype": "S1"} if values.dtype.kind == "O"
                                 else {"_FillValue": None})
               for name, (dims, values, attrs) in parameter_variables(scene).items()})
    return ds


def state_dataset(model, state, report: SolveReport, history: str | None = None) -> xr.Dataset:
    """One solved state as a Dataset (see the module docstring); ``history``: the
    call or command line that made it (default: a ``fipymodel.solve`` call)."""
    return with_parameters(_dataset(model, state, report_attrs(report), history), model.scene)


#: the per-snapshot records of a transient: name, long_name, dtype
RECORDS = (("snapshot_reason", "why the steps up to this snapshot stopped ('converged' if all "
                               "did)", str),
           ("worst_residual", "largest final scale-free residual of any step so far", float),
           ("steps_taken", "time steps taken so far", np.int32),
           ("newton_iterations", "Newton iterations so far (all steps)", np.int32),
           ("time_error_estimate", "largest local time-error estimate of the steps since the "
                                   "snapshot before (NaN: no time_tolerance)", float),
           ("steps_rejected", "time steps rejected so far (failed Newton solves, local errors "
                              "above time_tolerance)", np.int32))


class SnapshotDatasets:
    """The Dataset of each snapshot of a march, made once.

    A transient's result is written after every snapshot with all the
    snapshots so far; the ones before are the same states with the same
    records, so their Datasets (fields, face variables, diagnostics) are kept
    here and made again only for a state, record, model or history that is
    not the one they were made of.
    """

    def __init__(self):
        self._made: dict[int, tuple] = {}    # index -> (model, state, attrs, history, Dataset)

    def get(self, k: int, model, state, attrs: dict, history: str | None) -> xr.Dataset:
        """The Dataset of snapshot ``k`` (``_dataset(model, state, attrs, history)``)."""
        made = self._made.get(k)
        if (made is not None and made[0] is model and made[1] is state and made[2] == attrs
                and made[3] == history):
            return made[4]
        ds = _dataset(model, state, attrs, history)
        self._made[k] = (model, state, attrs, history, ds)
        return ds


def transient_dataset(model, states: list, report: TransientReport,
                      history: str | None = None, *, planned: int | None = None,
                      next_dt: float | None = None,
                      snapshots: SnapshotDatasets | None = None) -> xr.Dataset:
    """The snapshots along ``time``, the per-snapshot records, and the attributes
    of the last snapshot (its ``reason``/``converged`` hold for the steps so far).

    ``planned``: the number of snapshots the run will make (default: these), so
    that a result written before the run ends says it is partial
    (``snapshots_done``, ``snapshots_planned``, ``complete``); ``next_dt``: the
    step controller's next step; ``snapshots``: the Datasets of the snapshots
    made for an earlier call of the same march (each snapshot's is made once).
    """
    snapshots = SnapshotDatasets() if snapshots is None else snapshots
    snaps = []
    for i, (state, record) in enumerate(zip(states, report.snapshots)):
        attrs = {"reason": record.reason, "converged": int(record.reason == "converged"),
                 "iterations": record.newton_iterations, "wall_time_s": record.wall_time,
                 "solver_path": report.solver,
                 **{f"residual_{k}": float(v) for k, v in record.residuals.items()}}
        snaps.append(snapshots.get(i, model, state, attrs, history))
    fields = [snap.drop_vars("mask").expand_dims(time=[r.time])
              for snap, r in zip(snaps, report.snapshots)]
    ds = xr.concat(fields, dim="time", combine_attrs="override")  # variables keep long_name, units
    ds.attrs = dict(snaps[-1].attrs)               # diagnostics of the last snapshot
    ds["time"].attrs.update(long_name="non-dimensional time", units="1",
                            description="time in units of the time scale 1 / (alpha0 pc) of "
                                        "MODEL.md section 2 (scale_time_s for a dimensional "
                                        "scene); not a CF time axis (no epoch)")
    values = {"snapshot_reason": [r.reason for r in report.snapshots],
              "worst_residual": [r.worst_residual for r in report.snapshots],
              "steps_taken": [r.steps for r in report.snapshots],
              "newton_iterations": [r.newton_iterations for r in report.snapshots],
              "time_error_estimate": [r.time_error_estimate for r in report.snapshots],
              "steps_rejected": [r.steps_rejected for r in report.snapshots]}
    added = {"mask": snaps[-1]["mask"]}           # one update: one merge, not seven
    for name, long_name, dtype in RECORDS:
        attrs = {"long_name": long_name} if dtype is str else {"long_name": long_name,
                                                                  "units": "1"}
        added[name] = ("time", np.asarray(values[name], dtype=object if dtype is str else dtype),
                       attrs)
    ds.update(added)
    lin = report.linear
    ds.attrs.update({"steps": report.steps, "rejected_steps": report.rejected_steps,
                     "largest_dt": report.largest_dt,
                     "relative_change_last_snapshots": report.relative_change_last_snapshots,
                     "relative_change_times": (np.asarray(report.relative_change_times)
                                               if report.relative_change_times else "none"),
                     "initial_state": report.initial_state, "wall_time_s": report.wall_time,
                     "linear_backend": lin.backend, "linear_factorizations": lin.factorizations,
                     "linear_solves": lin.solves, "linear_krylov_iterations": lin.krylov_iterations,
                     "linear_attempts": lin.attempts_text()})
    planned = len(states) if planned is None else planned
    ds.attrs.update({"snapshots_done": len(states), "snapshots_planned": planned,
                     "complete": int(len(states) == planned)})
    if next_dt is not None:
        ds.attrs["next_dt"] = float(next_dt)
    return without_coordinate_fill(with_parameters(ds, model.scene))
