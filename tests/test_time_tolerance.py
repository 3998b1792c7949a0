"""Error control in time: ``time_tolerance`` chooses dt from implicit Euler's
local-error estimate (``timestep.local_error``, ``timestep.ErrorController``).

paper-startup at n = 10 to t = 0.05 (snapshots 0.01, 0.05) against a
fixed-step reference: Richardson's 2 x(dt/2) - x(dt) from dt = 1e-3 and 5e-4
(second order; it differs from the dt = 5e-4 run by 4.7e-2 at t = 0.01, and its
own error is ~1e-3 there, ~5e-5 at t = 0.05).  The error of a run is, per
snapshot, the largest over vx, vy, p, J of max|f - f_ref| / max|f_ref|.
"""

import dataclasses
import numpy as np
import pytest

import fipymodel as fm
from fipymodel.solvers import timestep, transient

TIMES = [0.01, 0.05]
KW = dict(dt_max=10.0, tolerance=1e-8, initial="empty")
TOLERANCES = (1e-1, 1e-2, 1e-3)


@pytest.fixture(scope="module")
def model():
    return fm.Model(fm.scene("paper-startup", n=10))


def fields(model, state):
    return {u.name: state[u.name] for u in model.unknowns}


@pytest.fixture(scope="module")
def reference(model):
    coarse, _ = transient.march(model, times=TIMES, dt=1e-3, adaptive_dt=False,
                                time_tolerance=None, **KW)
    fine, _ = transient.march(model, times=TIMES, dt=5e-4, adaptive_dt=False,
                              time_tolerance=None, **KW)
    return [{k: 2 * f[k] - c[k] for k in fields(model, f)} for c, f in zip(coarse, fine)]


def errors(states, reference):
    return np.array([max(np.abs(s[k] - r[k]).max() / np.abs(r[k]).max() for k in r)
                     for s, r in zip(states, reference)])


@pytest.fixture(scope="module")
def runs(model):
    """tolerance -> (states, report, checkpoints, judged): ``judged`` holds every
    (estimate, accepted) the controller decided on."""
    out = {}
    real = timestep.ErrorController.judge
    for tol in TOLERANCES:
        judged = []

        def recording(self, step, estimate, judged=judged):
            accepted = real(self, step, estimate)
            judged.append((estimate, accepted))
            return accepted

        checkpoints = []
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(timestep.ErrorController, "judge", recording)
            states, report = transient.march(model, times=TIMES, dt=1e-3, adaptive_dt=True,
                                             time_tolerance=tol, on_snapshot=checkpoints.append,
                                             **KW)
        out[tol] = states, report, checkpoints, judged
    return out


def test_a_tighter_tolerance_takes_more_steps_and_errs_less(runs, reference):
    """Measured (n = 10): 16 / 43 / 127 steps; errors (t = 0.01, 0.05) 0.119, 0.095 /
    0.050, 0.038 / 0.023, 0.013.  A tolerance on each step's local error
    (dt ~ tol^(1/2), BDF1's local error dt^2/2 |x''|) gives N ~ tol^(-1/2) steps and a
    global error ~ N tol ~ tol^(1/2): steps x sqrt(10) = 3.2 per decade (measured
    2.7, 3.0), errors / 10^(1/2) per decade (measured exponents 0.33-0.45)."""
    steps = np.array([runs[tol][1].steps for tol in TOLERANCES])
    err = np.array([errors(runs[tol][0], reference) for tol in TOLERANCES])
    assert np.all(np.diff(steps) > 0) and np.all(np.diff(err, axis=0) < 0)
    assert np.all((2.0 < steps[1:] / steps[:-1]) & (steps[1:] / steps[:-1] < 4.5)), steps
    exponent = np.log10(err[:-1] / err[1:])            # per decade of the tolerance
    assert np.all((0.25 < exponent) & (exponent < 0.75)), exponent
    assert np.all(err[-1] < 0.03) and np.all(err[0] > 0.05)
    newton = [runs[tol][1].snapshots[-1].newton_iterations for tol in TOLERANCES]
    assert newton == sorted(newton)


def test_the_estimate_measures_the_local_error(model, runs):
    """From the checkpoint at t = 0.01 (x_n, x_{n-1}, the last dt): one step of dt
    against eight of dt/8 (the local error of dt is 8/7 of their difference);
    measured actual / estimate 0.63-1.23 for dt/2, dt, 2 dt at tolerances 1e-2, 1e-3."""
    names = [u.name for u in model.unknowns]
    for tol in (1e-2, 1e-3):
        cp = runs[tol][2][0]
        x = cp.states[-1]
        for dt in (cp.dt / 2, cp.dt, 2 * cp.dt):
            one = transient.implicit_euler_step(model, x, dt, tolerance=1e-10).state
            fine = x
            for _ in range(8):
                fine = transient.implicit_euler_step(model, fine, dt / 8, tolerance=1e-10).state
            estimate = timestep.local_error(cp.previous, fields(model, x), fields(model, one),
                                            cp.last_step, dt)
            actual = max(8 / 7 * np.abs(one[k] - fine[k]).max() / np.abs(one[k]).max()
                         for k in names)
            assert 0.5 < actual / estimate < 2.0, (tol, dt, actual, estimate)


def test_default_none_is_the_march_without_error_control(model):
    """time_tolerance None (the scene's default) doubles dt as before: the parent
    commit's 7 steps (t = 0.001, 0.003, 0.007, 0.01, 0.018, 0.034, 0.05) and 13 / 22
    Newton iterations; the fields are those of a march whose estimate is NaN
    throughout, bit for bit, and the records carry no estimate."""
    times = []
    progress = lambda steps, values: times.append(values["t"])            # noqa: E731
    kw = dict(times=TIMES, dt=1e-3, adaptive_dt=True, **KW)
    by_scene, report = transient.march(model, **kw, progress=progress)
    explicit, again = transient.march(model, **kw, time_tolerance=None)
    assert times == pytest.approx([0.001, 0.003, 0.007, 0.01, 0.018, 0.034, 0.05], rel=1e-12)
    assert [(r.steps, r.newton_iterations) for r in report.snapshots] == [(4, 13), (7, 22)]
    assert (report.steps, report.largest_dt, report.rejected_steps) == (7, 0.016, 0)
    assert all(np.isnan(r.time_error_estimate) for r in report.snapshots)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(transient, "local_error", lambda *args: float("nan"))
        blind, _ = transient.march(model, **kw, time_tolerance=None)
    for a, b, c in zip(by_scene, explicit, blind):
        np.testing.assert_array_equal(a.flux, b.flux)
        np.testing.assert_array_equal(a.flux, c.flux)
        for name in a.fields:
            np.testing.assert_array_equal(a[name], b[name], err_msg=name)
            np.testing.assert_array_equal(a[name], c[name], err_msg=name)
    same = lambda r: (r.time, r.reason, r.worst_residual, r.steps, r.newton_iterations,   # noqa
                      r.residuals, repr(r.time_error_estimate), r.steps_rejected)
    assert [same(r) for r in report.snapshots] == [same(r) for r in again.snapshots]


def test_rejected_steps_are_counted_and_none_above_the_tolerance_accepted(runs):
    """Every estimate above the tolerance was rejected and counted, every accepted
    one is at most the tolerance, and each snapshot records the largest of its
    interval (measured 1 / 2 / 4 rejections)."""
    for tol in TOLERANCES:
        _, report, _, judged = runs[tol]
        estimates = np.array([e for e, _ in judged])
        accepted = np.array([a for _, a in judged])
        assert report.rejected_steps == np.sum(~accepted) >= 1
        assert report.snapshots[-1].steps_rejected == report.rejected_steps
        assert np.all(estimates[accepted & np.isfinite(estimates)] <= tol)
        assert np.all(estimates[~accepted] > tol)
        assert report.steps == np.sum(accepted)
        recorded = [r.time_error_estimate for r in report.snapshots]
        assert all(0 < e <= tol for e in recorded), recorded
        assert max(recorded) == pytest.approx(np.nanmax(estimates[accepted]), rel=0)


def test_a_resumed_march_takes_the_same_steps(model, runs):
    """Resumed from the checkpoint at t = 0.01 (the controller's dt, x_{n-1}, the last
    dt): the same steps and rejections, the fields to below the Newton tolerance."""
    states, report, checkpoints, _ = runs[1e-2]
    cp = checkpoints[0]
    assert cp.previous is not None and cp.last_step > 0
    again, resumed = transient.march(model, times=TIMES, dt=1e-3, adaptive_dt=True,
                                     time_tolerance=1e-2, resume=cp, **KW)
    assert (resumed.steps, resumed.rejected_steps) == (report.steps, report.rejected_steps)
    assert resumed.largest_dt == pytest.approx(report.largest_dt, rel=1e-6)
    assert resumed.snapshots[-1].time_error_estimate == pytest.approx(
        report.snapshots[-1].time_error_estimate, rel=1e-4)
    for name in again[-1].fields:
        scale = np.max(np.abs(states[-1][name]))
        np.testing.assert_allclose(again[-1][name], states[-1][name], rtol=0, atol=1e-7 * scale,
                                   err_msg=name)


def test_the_controller_lands_on_snapshots_without_slivers():
    control = timestep.ErrorController(dt=0.4, dt_max=10.0, tolerance=1e-2)
    assert control.step_to(0.0, 1.0) == 0.4
    assert control.step_to(0.4, 1.0) == pytest.approx(0.3)      # half of 0.6, not 0.4 + 0.2
    assert control.step_to(0.7, 1.0) == pytest.approx(0.3)
    assert control.judge(0.4, float("nan")) and control.dt == 0.4        # no history
    assert not control.judge(0.4, 4e-2) and control.dt == pytest.approx(0.4 * 0.9 / 2)
    assert not control.judge(0.4, float("inf")) and control.dt == pytest.approx(0.08)
    control.dt = 0.4
    assert control.judge(0.4, 0.0) and control.dt == 0.8                 # MAX_GROWTH
    assert control.judge(0.1, 1e-5) and control.dt == 0.8                # cut step: planned dt kept
    assert control.judge(0.1, 1e-2) and control.dt == pytest.approx(0.09)   # ... unless too large
    control.dt_max = 0.5
    assert control.judge(0.4, 1e-4) and control.dt == 0.5


def test_time_tolerance_needs_adaptive_dt(model):
    with pytest.raises(ValueError, match="needs adaptive_dt"):
        transient.march(model, times=[0.01], dt=1e-3, adaptive_dt=False, time_tolerance=1e-2,
                        **KW)


def test_a_march_resumed_from_its_file_takes_the_same_steps(model, runs, tmp_path):
    """The checkpoint at t = 0.01 written as a partial result and read back: the
    estimate's history (x_{n-1} exactly, the last dt) survives the file, and the march
    resumed from it takes the uninterrupted run's steps and rejections."""
    from fipymodel.output.checkpoint import checkpoint_dataset, checkpoint_from_result
    from fipymodel.output.storage import write_netcdf
    import xarray as xr
    states, report, checkpoints, _ = runs[1e-2]
    cp = checkpoints[0]
    # a pace window begun mid-march (StepLog.slow_pace) survives the file too
    cp = dataclasses.replace(cp, log=dataclasses.replace(cp.log, pace_steps=3, pace_time=0.004))
    path = write_netcdf(checkpoint_dataset(model, cp), tmp_path / "partial.nc")
    read = checkpoint_from_result(xr.load_dataset(path), model, TIMES)
    assert (read.log.pace_steps, read.log.pace_time) == (3, 0.004)
    assert read.last_step == cp.last_step and set(read.previous) == set(cp.previous)
    for name in cp.previous:
        np.testing.assert_array_equal(read.previous[name], cp.previous[name], err_msg=name)
    assert read.report.snapshots[0].time_error_estimate == cp.report.snapshots[0].time_error_estimate
    _, resumed = transient.march(model, times=TIMES, dt=1e-3, adaptive_dt=True,
                                 time_tolerance=1e-2, resume=read, **KW)
    assert (resumed.steps, resumed.rejected_steps) == (report.steps, report.rejected_steps)


def test_a_scene_with_a_tolerance_and_a_fixed_dt_is_refused_before_solving():
    with pytest.raises(fm.ParameterError, match="time_tolerance=0.01 chooses the time steps"):
        fm.scene("paper-startup", n=10, time_tolerance=1e-2, adaptive_dt=False)
