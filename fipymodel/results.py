"""Results as self-describing xarray Datasets on the full rectangle.

Dims ``("y", "x")`` (plus ``time`` for transients), NaN outside the medium,
a ``mask`` variable, ``long_name`` and ``units`` on every variable, and
attributes holding every scene parameter by its name, the solver's reason,
iterations, final residuals, wall time and the fipymodel and FiPy versions.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from .flow import FlowState
from .microinertia import bound_margin

__all__ = ["state_dataset", "FIELD_META", "diagnostics", "SOLVER_COUNTERS"]

FIELD_META = {
    "vx": ("horizontal velocity", "1"),
    "vy": ("vertical velocity", "1"),
    "p": ("pressure", "1"),
    "J": ("microinertia", "1"),
    "eta": ("viscosity", "1"),
}


#: counts of solver events carried into the attributes (when the solver made
#: them): linear-algebra work, Newton steps halved by the line search, steps
#: whose block GMRES failed (flow-only step + Picard J update), trial steps
#: rejected because the laws overflowed or gave NaN, cells of J projected
#: onto its bounds (in the last step: zero in a converged result; in total),
#: and the pseudo-transient start's steps
SOLVER_COUNTERS = ("linear_factorizations", "linear_solves", "linear_krylov_iterations",
                   "damped_steps", "gmres_fallbacks", "nonfinite_trial_steps",
                   "projected_cells_last_iteration", "projected_cells_total",
                   "continuation_steps", "continuation_failed_steps",
                   "continuation_nonfinite_steps", "continuation_settled", "coarse_failures")


def _attr(value):
    """netCDF-safe attribute value."""
    if isinstance(value, bool):
        return int(value)
    if value is None:
        return "none"
    if isinstance(value, (tuple, list)):
        return np.asarray(value, dtype=float) if value else "none"
    if isinstance(value, (int, float, str, np.integer, np.floating)):
        return value
    return str(value)


def diagnostics(model, state: FlowState) -> dict:
    """Numbers every result reports: flow rates, extremes, bound violations.

    ``fraction_J_outside`` is the fraction of cells with J outside [J*, J0]
    by more than ``microinertia.bound_margin(J0)``; J* = 1, or 0 in a
    transient from the empty crusher (J = 0 where no grain has arrived yet).
    It is counted from the returned J, which the solver judged unprojected
    (see ``coupled.py``).
    """
    inflow, outflow = model.disc.boundary_flow_rates(state.flux)
    out = {"inflow_rate": inflow, "outflow_rate": outflow,
           "mass_balance_error": abs(inflow - outflow) / max(abs(inflow), abs(outflow), 1e-300),
           "max_abs_vy": float(np.max(np.abs(state.w))),
           "max_abs_vx": float(np.max(np.abs(state.u))),
           "max_p": float(np.max(state.p)), "min_p": float(np.min(state.p)),
           "fraction_p_negative": float(np.mean(state.p < 0))}
    if model.micro is not None and state.J is not None:
        scene = model.scene
        low = 0.0 if (scene.transient and scene.initial == "empty") else 1.0
        margin = bound_margin(scene.J0)
        outside = (state.J < low - margin) | (state.J > scene.J0 + margin)
        out.update({"min_J": float(np.min(state.J)), "max_J": float(np.max(state.J)),
                    "J_lower_bound": low, "fraction_J_outside": float(np.mean(outside))})
    return out


def state_dataset(model, state: FlowState, info: dict) -> xr.Dataset:
    """One solved state as a Dataset (see the module docstring)."""
    import fipy
    from . import __version__

    grid = model.grid
    fields = {"vx": state.u, "vy": state.w, "p": state.p}
    J = state.J if state.J is not None else None
    if J is not None:
        fields["J"] = J
    fields["eta"] = model.eta_cell(J)
    data = {}
    for name, values in fields.items():
        long_name, units = FIELD_META[name]
        data[name] = (("y", "x"), grid.to_full(values), {"long_name": long_name, "units": units})
    data["mask"] = (("y", "x"), grid.mask.astype(np.int8),
                    {"long_name": "1 inside the medium, 0 outside", "units": "1"})
    coords = {"x": ("x", grid.x, {"long_name": "horizontal position (cell centre)", "units": "1"}),
              "y": ("y", grid.y, {"long_name": "height (cell centre)", "units": "1"})}
    attrs = {k: _attr(v) for k, v in model.scene.parameters().items()}
    solver_attrs = {"reason": info["reason"], "converged": int(bool(info["converged"])),
                    "iterations": int(info["iterations"]), "wall_time_s": float(info["wall_time_s"]),
                    "solver_path": info["solver"]}
    for key, value in info.get("residuals", {}).items():
        solver_attrs[f"residual_{key}"] = float(value)
    for key in ("time_assembly_s", "time_linear_s", "time_microinertia_s", "time_other_s",
                "time_coarse_levels_s", "time_continuation_s", "continuation_time"):
        if key in info:
            solver_attrs[key] = float(info[key])
    for key in SOLVER_COUNTERS:
        if key in info:
            solver_attrs[key] = int(info[key])
    if "cold_start_failure" in info:
        solver_attrs["cold_start_failure"] = info["cold_start_failure"]
    if "linear_backend" in info:
        solver_attrs["linear_backend"] = info["linear_backend"]
    if "coarse_levels" in info:
        solver_attrs["coarse_levels"] = np.asarray(info["coarse_levels"], dtype=np.int32)
        solver_attrs["coarse_iterations"] = np.asarray(info["coarse_iterations"], dtype=np.int32)
    attrs.update(solver_attrs)
    attrs.update({k: _attr(v) for k, v in diagnostics(model, state).items()})
    attrs.update({"h": grid.h, "number_of_cells": grid.number_of_cells,
                  **grid.representation_attrs(),       # outlet_width_represented, grid_note
                  "fipymodel_version": __version__, "fipy_version": fipy.__version__,
                  "Conventions": "CF-1.8"})
    return xr.Dataset(data, coords=coords, attrs=attrs)
