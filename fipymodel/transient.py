"""Transient runs: implicit Euler in time, with an adaptive step.

Each step solves the implicit-Euler equations at ``t + dt`` (momentum with
``TransientTerm``, continuity, J with its own ``TransientTerm``) by the same
Newton flow steps and J updates as the steady solver, to the scene's
tolerance.  With ``adaptive_dt`` the step doubles per step (up to
``dt_max``) while a step converges in few iterations and shrinks by 4 on a
failed step; it is cut to land exactly on each snapshot time, so reaching
t = 105 from dt = 0.001 takes tens of steps, not 10^5.

Each snapshot's ``reason`` is computed from the steps that led to it:
``converged`` only if every step so far ended with the monitor's
``converged`` and every final residual within the tolerance; otherwise the
first failing step's reason (the monitor's, or ``not-converged`` when a
residual is above the tolerance) sticks to all later snapshots.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
import xarray as xr

from .convergence import Monitor, SolverDivergedError, SolverStagnatedError
from .coupled import apply_correction, newton_flow_step
from .flow import FlowState
from .linsolve import DirectSolver, LinearSolveError
from .microinertia import ProductionLawError
from .results import state_dataset

__all__ = ["march", "implicit_euler_step", "StepLog"]

log = logging.getLogger("fipymodel")

GROWTH, SHRINK, EASY_STEP = 2.0, 0.25, 5
MIN_DT = 1e-9


def implicit_euler_step(model, old: FlowState, dt: float, *, tolerance: float,
                        max_iterations: int = 30, solver: DirectSolver | None = None,
                        info: dict | None = None):
    """One implicit-Euler step from ``old``: returns ``(state, iterations, residuals)``.

    ``info``, if given, receives the monitor's ``reason`` for the step.
    """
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
    projected = 0
    for it in range(max_iterations + 1):
        system = newton_flow_step(model, state, dt=dt, old=old, couple_J=True)
        residuals = dict(zip(("momentum", "continuity", "microinertia"), system.residuals))
        if monitor.check(it, residuals):
            if not projected:
                if info is not None:
                    info["reason"] = monitor.reason
                return state, it, residuals
            # small residuals of a J clipped onto its bounds are not a solution
            monitor.veto(it, f"{projected} cells of J were projected onto their bounds")
        if it == max_iterations:
            monitor.not_converged(it, residuals)
        projected = apply_correction(model, state, system, system.correction(solver, {}),
                                     dt=dt, J_old=old.J)
    raise AssertionError("unreachable")


def relative_state_change(a: FlowState, b: FlowState) -> float:
    """Largest max-norm change of v, p (and J) relative to each field's scale."""
    num = 0.0
    for x, y in ((a.u, b.u), (a.w, b.w), (a.p, b.p)) + (((a.J, b.J),) if a.J is not None else ()):
        scale = max(np.abs(x).max(), np.abs(y).max(), 1e-300)
        num = max(num, np.abs(x - y).max() / scale)
    return float(num)


@dataclass
class StepLog:
    """What the steps so far did: counts, the worst final residual, the first failure."""

    tolerance: float
    steps: int = 0
    iterations: int = 0
    largest_dt: float = 0.0
    worst_residual: float = 0.0
    reason: str = "converged"

    def add(self, dt: float, iterations: int, residuals: dict, monitor_reason: str) -> None:
        """Count one accepted step; the first one that did not converge names the reason."""
        self.steps += 1
        self.iterations += iterations
        self.largest_dt = max(self.largest_dt, dt)
        worst = max(residuals.values(), default=0.0)
        self.worst_residual = max(self.worst_residual, worst)
        if self.reason == "converged":
            if monitor_reason != "converged":
                self.reason = monitor_reason
            elif not worst <= self.tolerance:
                self.reason = "not-converged"


def march(model, progress=None) -> xr.Dataset:
    """Run the scene's transient; a Dataset with a ``time`` dimension.

    Snapshot times are ``scene.snapshots`` (default: ``t_end`` only).  Along
    ``time``: ``reason`` (computed, see the module docstring),
    ``worst_residual`` (the largest final residual of any step so far),
    ``steps_taken`` and ``newton_iterations`` (cumulative).  The attributes
    describe the last snapshot (its ``reason``/``converged`` hold for the whole
    run), the steps taken, the largest dt and ``relative_change_last_snapshots``
    between the two snapshots named in ``relative_change_times``.
    """
    scene = model.scene
    state = model.initial_state(scene.initial)
    times = list(scene.snapshots) or [scene.t_end]
    if times[-1] < scene.t_end:
        times.append(scene.t_end)
    t, dt = 0.0, scene.dt
    solver = DirectSolver(backend=scene.linear_solver)
    t0 = time.perf_counter()
    steps_log = StepLog(tolerance=scene.tolerance)
    snaps, records, last_residuals = [], [], {}
    previous_snapshot = None
    change_last = float("nan")
    for target in times:
        while t < target * (1 - 1e-12):
            step = min(dt, target - t)
            step_info = {}
            try:
                new, its, last_residuals = implicit_euler_step(
                    model, state, step, tolerance=scene.tolerance, solver=solver, info=step_info)
            except SolverStagnatedError:
                raise                       # round-off: a smaller dt cannot help
            except ProductionLawError as exc:
                raise exc.stop(steps_log.steps, last_residuals) from exc
            except (SolverDivergedError, LinearSolveError, FloatingPointError) as exc:  # noqa: PERF203
                if not scene.adaptive_dt or step * SHRINK < MIN_DT:
                    raise SolverDivergedError(
                        "diverged-time-step", steps_log.steps, getattr(exc, "residuals", {}),
                        "use a smaller dt" + ("" if scene.adaptive_dt else " or adaptive_dt=true"),
                        f"the step from t={t:.6g} with dt={step:.3g} failed: {exc}") from exc
                dt = step * SHRINK
                log.info("step from t=%.6g failed (dt=%.3g: %s); retrying with dt=%.3g", t, step, exc, dt)
                continue
            state, t = new, t + step
            log.debug('t=%.4g dt=%.3g its=%d', t, step, its)
            steps_log.add(step, its, last_residuals, step_info.get("reason", "not-converged"))
            if progress is not None:
                progress(steps_log.steps, {"t": t, **last_residuals})
            if scene.adaptive_dt and its <= EASY_STEP and step >= dt * (1 - 1e-12):
                dt = min(dt * GROWTH, scene.dt_max)
        if previous_snapshot is not None:
            change_last = relative_state_change(state, previous_snapshot)
        previous_snapshot = state.copy()
        wall = time.perf_counter() - t0
        info = {"solver": "implicit-euler", "reason": steps_log.reason,
                "converged": steps_log.reason == "converged",
                "iterations": steps_log.iterations, "residuals": last_residuals,
                "wall_time_s": wall}
        snaps.append((t, state_dataset(model, state, info)))
        records.append((steps_log.reason, steps_log.worst_residual, steps_log.steps,
                        steps_log.iterations))
        log.info("snapshot t=%.6g after %d steps (%.1f s): %s", t, steps_log.steps, wall,
                 steps_log.reason)
    ds = _stack(snaps, records)
    ds.attrs.update({"steps": steps_log.steps, "largest_dt": steps_log.largest_dt,
                     "relative_change_last_snapshots": change_last,
                     "relative_change_times": (np.asarray([snaps[-2][0], snaps[-1][0]])
                                               if len(snaps) > 1 else "none"),
                     "initial_state": scene.initial,
                     "wall_time_s": time.perf_counter() - t0})
    return ds


#: the per-snapshot records of ``march``: name, long_name, dtype
RECORDS = (("reason", "why the steps up to this snapshot stopped ('converged' if all did)", str),
           ("worst_residual", "largest final scale-free residual of any step so far", float),
           ("steps_taken", "time steps taken so far", np.int32),
           ("newton_iterations", "Newton iterations so far (all steps)", np.int32))


def _stack(snaps: list, records: list) -> xr.Dataset:
    """The snapshots along ``time``, with the per-snapshot records and the last one's attributes."""
    fields = [snap.drop_vars("mask").expand_dims(time=[tt]) for tt, snap in snaps]
    ds = xr.concat(fields, dim="time", combine_attrs="override")  # variables keep long_name, units
    last = snaps[-1][1]
    ds["mask"] = last["mask"]
    ds.attrs = dict(last.attrs)               # diagnostics of the last snapshot
    ds["time"].attrs.update(long_name="time", units="1")
    for k, (name, long_name, dtype) in enumerate(RECORDS):
        ds[name] = ("time", np.asarray([r[k] for r in records], dtype=dtype),
                    {"long_name": long_name, "units": "1"})
    return ds
