"""The summary of a result that ``fipymodel run`` prints (a few lines of its attributes)."""

from __future__ import annotations

import numpy as np

__all__ = ["summary", "SOLVER_EVENTS"]

#: solver events worth a line in the summary when they happened
SOLVER_EVENTS = ("damped_steps", "gmres_fallbacks", "segregated_steps",
                 "nonfinite_trial_steps",
                 "projected_cells_total", "continuation_steps", "coarse_failures")


def summary(ds, elapsed: float | None = None) -> str:
    """The lines ``fipymodel run`` prints: solver outcome, residuals, time and linear
    backend, outflow, the outlet as represented, a transient's snapshots and steps, each
    solved balance's headline numbers (J, T, omega), wall force, extremes, the solver
    events that happened.  ``elapsed``: the whole command's wall time (the solve's own
    is ``wall_time_s``)."""
    a = ds.attrs
    spent = (f"  wall time   {elapsed:.2f} s in all, the solve {a['wall_time_s']:.2f} s"
             if elapsed is not None else f"  wall time   {a['wall_time_s']:.2f} s")
    lines = [f"scene {a['name']}  n={a['n']}  cells={a['number_of_cells']}  solver={a['solver_path']}",
             f"  reason      {a['reason']} (converged={bool(a['converged'])}) after {a['iterations']} iterations"
             + (f" (first guess from n = {', '.join(str(int(v)) for v in np.atleast_1d(a['coarse_levels']))}:"
                f" {', '.join(str(int(v)) for v in np.atleast_1d(a['coarse_iterations']))} iterations)"
                if "coarse_levels" in a else ""),
             "  residuals   " + "  ".join(f"{k[9:]}={a[k]:.2e}" for k in a if k.startswith("residual_")),
             spent + _linear(a),
             f"  outflow     {a['outflow_rate']:.6g} (inflow {a['inflow_rate']:.6g}, "
             f"balance error {a['mass_balance_error']:.1e})",
             f"  outlet      {a['outlet_width_represented']:.4g} wide on the grid"
             + ("" if a.get("grid_note", "none") == "none" else f" ({a['grid_note']})")]
    if "time" in ds.dims:
        times = ", ".join(f"{t:g}" for t in ds["time"].values)
        lines.append(f"  snapshots   {a.get('snapshots_done', ds.sizes['time'])} of "
                     f"{a.get('snapshots_planned', ds.sizes['time'])} (t = {times}) in "
                     f"{int(a['steps'])} steps, largest dt {a['largest_dt']:.3g}")
    lines += [
             f"  max |vy|    {a['max_abs_vy']:.6g}   max p {a['max_p']:.6g}   min p {a['min_p']:.4g}",
             f"  walls       force ({a['wall_force_x']:.3g}, {a['wall_force_y']:.6g}) (fm.wall)"]
    if "outlet_mean_J" in a:
        lines.append(f"  outlet J    {a['outlet_mean_J']:.6g} (flux-weighted, fm.outlet)")
    if "min_J" in a:
        lines.append(f"  J range     [{a['min_J']:.4g}, {a['max_J']:.4g}]   cells with p<0: "
                     f"{100 * a['fraction_p_negative']:.2f} %   J outside "
                     f"[{a.get('J_lower_bound', 1):g}, J0]: {100 * a['fraction_J_outside']:.2f} %")
    if "max_T" in a:
        lines.append(f"  T           outlet mean {a['outlet_mean_T']:.6g}   max {a['max_T']:.6g}   "
                     f"dissipated power {a['dissipated_power']:.6g}")
    if "omega" in ds:
        from fipymodel.output.derived import outlet     # xarray: not needed before
        lines.append(f"  omega       max |omega| {float(np.nanmax(np.abs(ds['omega'].values))):.6g}   "
                     f"outlet mean {float(np.atleast_1d(outlet(ds)['mean_omega'].values)[-1]):.4g}")
    for key in [k for k in a if k.startswith("outlet_mean_") and k[12:] not in ("J", "T")]:
        name = key[12:]
        if f"min_{name}" in a:          # a declared field (balances.transport diagnostics)
            lines.append(f"  {name:<11} outlet mean {a[key]:.6g}   range [{a[f'min_{name}']:.4g}, "
                         f"{a[f'max_{name}']:.4g}]")
    events = {k: int(a[k]) for k in SOLVER_EVENTS if a.get(k)}
    if events:
        lines.append("  events      " + "  ".join(f"{k}={v}" for k, v in events.items()))
    return "\n".join(lines)


def _linear(a) -> str:
    """The linear backend used and its work (``linear_solver='auto'`` chooses it)."""
    if "linear_backend" not in a:
        return ""
    built = "AMG preconditioners" if a["linear_backend"] == "iterative" else "factorisations"
    return (f"   linear {a['linear_backend']} ({int(a['linear_factorizations'])} {built}, "
            f"{int(a['linear_krylov_iterations'])} GMRES iterations)")
