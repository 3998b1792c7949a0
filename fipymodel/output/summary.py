"""The summary of a result that ``fipymodel run`` prints (a few lines of its attributes)."""

from __future__ import annotations

import numpy as np

__all__ = ["summary", "SOLVER_EVENTS"]

#: solver events worth a line in the summary when they happened
SOLVER_EVENTS = ("damped_steps", "gmres_fallbacks", "nonfinite_trial_steps",
                 "projected_cells_total", "continuation_steps", "coarse_failures")


def summary(ds) -> str:
    """The lines ``fipymodel run`` prints: solver outcome, residuals, time and linear
    backend, outflow, outlet J and wall force, extremes, the solver events that happened."""
    a = ds.attrs
    lines = [f"scene {a['name']}  n={a['n']}  cells={a['number_of_cells']}  solver={a['solver_path']}",
             f"  reason      {a['reason']} (converged={bool(a['converged'])}) after {a['iterations']} iterations"
             + (f" (first guess from n = {', '.join(str(int(v)) for v in np.atleast_1d(a['coarse_levels']))}:"
                f" {', '.join(str(int(v)) for v in np.atleast_1d(a['coarse_iterations']))} iterations)"
                if "coarse_levels" in a else ""),
             "  residuals   " + "  ".join(f"{k[9:]}={a[k]:.2e}" for k in a if k.startswith("residual_")),
             f"  wall time   {a['wall_time_s']:.2f} s" + _linear(a),
             f"  outflow     {a['outflow_rate']:.6g} (inflow {a['inflow_rate']:.6g}, "
             f"balance error {a['mass_balance_error']:.1e})",
             f"  max |vy|    {a['max_abs_vy']:.6g}   max p {a['max_p']:.6g}   min p {a['min_p']:.4g}",
             f"  walls       force ({a['wall_force_x']:.3g}, {a['wall_force_y']:.6g}) (fm.wall)"]
    if "outlet_mean_J" in a:
        lines.append(f"  outlet J    {a['outlet_mean_J']:.6g} (flux-weighted, fm.outlet)")
    if "min_J" in a:
        lines.append(f"  J range     [{a['min_J']:.4g}, {a['max_J']:.4g}]   cells with p<0: "
                     f"{100 * a['fraction_p_negative']:.2f} %   J outside "
                     f"[{a.get('J_lower_bound', 1):g}, J0]: {100 * a['fraction_J_outside']:.2f} %")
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
