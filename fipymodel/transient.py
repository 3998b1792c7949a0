"""Transient runs: implicit Euler in time, with an adaptive step.

Each step solves the implicit-Euler equations at ``t + dt`` (momentum with
``TransientTerm``, continuity, J with its own ``TransientTerm``) by the same
Newton flow steps and J updates as the steady solver, to the scene's
tolerance.  With ``adaptive_dt`` the step doubles per step (up to
``dt_max``) while a step converges in few iterations and shrinks by 4 on a
failed step; it is cut to land exactly on each snapshot time, so reaching
t = 105 from dt = 0.001 takes tens of steps, not 10^5.
"""

from __future__ import annotations

import logging
import time

import numpy as np
import xarray as xr

from .convergence import Monitor, SolverDivergedError
from .coupled import apply_correction, newton_flow_step
from .flow import FlowState
from .linsolve import DirectSolver, LinearSolveError
from .results import state_dataset

__all__ = ["march", "implicit_euler_step"]

log = logging.getLogger("fipymodel")

GROWTH, SHRINK, EASY_STEP = 2.0, 0.25, 5
MIN_DT = 1e-9


def implicit_euler_step(model, old: FlowState, dt: float, *, tolerance: float,
                        max_iterations: int = 30, solver: DirectSolver | None = None):
    """One implicit-Euler step from ``old``: returns ``(state, iterations, residuals)``."""
    solver = solver or DirectSolver(backend="auto")
    state = old.copy()
    tol = {"momentum": tolerance, "continuity": tolerance}
    if model.micro is not None:
        tol["microinertia"] = tolerance
        if state.J is None:
            state.J = np.full(model.disc.nc, model.scene.J0)
    # growth_floor=1: a step starts from the old state, whose residual can be
    # 1e-17 (a filled crusher at rest), so any growth test would call the
    # first Newton update a divergence; a bad step shows as NaN or as
    # max_iterations, and the caller then shortens dt
    monitor = Monitor(tolerances=tol, label=f"step dt={dt:.3g}", log_every=1e9,
                      growth_floor=1.0, hint="reduce dt (or keep adaptive_dt on)")
    residuals = {}
    for it in range(max_iterations + 1):
        system = newton_flow_step(model, state, dt=dt, old=old, couple_J=True)
        residuals = dict(zip(("momentum", "continuity", "microinertia"), system.residuals))
        if monitor.check(it, residuals):
            return state, it, residuals
        if it == max_iterations:
            monitor.not_converged(it, residuals)
        apply_correction(model, state, system, system.correction(solver, {}), dt=dt, J_old=old.J)
    raise AssertionError("unreachable")


def relative_state_change(a: FlowState, b: FlowState) -> float:
    """Largest max-norm change of v, p (and J) relative to each field's scale."""
    num = 0.0
    for x, y in ((a.u, b.u), (a.w, b.w), (a.p, b.p)) + (((a.J, b.J),) if a.J is not None else ()):
        scale = max(np.abs(x).max(), np.abs(y).max(), 1e-300)
        num = max(num, np.abs(x - y).max() / scale)
    return float(num)


def march(model, progress=None) -> xr.Dataset:
    """Run the scene's transient; a Dataset with a ``time`` dimension.

    Snapshot times are ``scene.snapshots`` (default: ``t_end`` only).  The
    attributes report the steps taken, the largest dt used and the relative
    change between the last two snapshots.
    """
    scene = model.scene
    state = model.initial_state(scene.initial)
    times = list(scene.snapshots) or [scene.t_end]
    if times[-1] < scene.t_end:
        times.append(scene.t_end)
    t, dt = 0.0, scene.dt
    solver = DirectSolver(backend=scene.linear_solver)
    t0 = time.perf_counter()
    steps, iterations, largest_dt = 0, 0, 0.0
    snaps, last_residuals = [], {}
    previous_snapshot = None
    change_last = float("nan")
    for target in times:
        while t < target * (1 - 1e-12):
            step = min(dt, target - t)
            try:
                new, its, last_residuals = implicit_euler_step(
                    model, state, step, tolerance=scene.tolerance, solver=solver)
            except (SolverDivergedError, LinearSolveError, FloatingPointError) as exc:  # noqa: PERF203
                if not scene.adaptive_dt or step * SHRINK < MIN_DT:
                    raise SolverDivergedError(
                        "diverged-time-step", steps, getattr(exc, "residuals", {}),
                        "use a smaller dt" + ("" if scene.adaptive_dt else " or adaptive_dt=true"),
                        f"the step from t={t:.6g} with dt={step:.3g} failed: {exc}") from exc
                dt = step * SHRINK
                log.info("step from t=%.6g failed (dt=%.3g: %s); retrying with dt=%.3g", t, step, exc, dt)
                continue
            state, t = new, t + step
            log.debug('t=%.4g dt=%.3g its=%d', t, step, its)
            steps += 1
            iterations += its
            largest_dt = max(largest_dt, step)
            if progress is not None:
                progress(steps, {"t": t, **last_residuals})
            if scene.adaptive_dt and its <= EASY_STEP and step >= dt * (1 - 1e-12):
                dt = min(dt * GROWTH, scene.dt_max)
        if previous_snapshot is not None:
            change_last = relative_state_change(state, previous_snapshot)
        previous_snapshot = state.copy()
        wall = time.perf_counter() - t0
        info = {"solver": "implicit-euler", "reason": "converged", "converged": True,
                "iterations": iterations, "residuals": last_residuals, "wall_time_s": wall}
        snaps.append((t, state_dataset(model, state, info)))
        log.info("snapshot t=%.6g after %d steps (%.1f s)", t, steps, wall)
    fields = [snap.drop_vars("mask").expand_dims(time=[tt]) for tt, snap in snaps]
    ds = xr.concat(fields, dim="time", combine_attrs="override")  # variables keep long_name, units
    last = snaps[-1][1]
    ds["mask"] = last["mask"]
    ds.attrs = dict(last.attrs)               # diagnostics of the last snapshot
    ds["time"].attrs.update(long_name="time", units="1")
    ds.attrs.update({"steps": steps, "largest_dt": largest_dt,
                     "relative_change_last_snapshots": change_last,
                     "initial_state": scene.initial,
                     "wall_time_s": time.perf_counter() - t0})
    return ds
