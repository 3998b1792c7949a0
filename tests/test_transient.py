"""Transient start-up: implicit Euler with adaptive dt reaches the steady state."""

import numpy as np
import pytest

import fipymodel as fm
from fipymodel.output import statements as st
from fipymodel.solvers import transient


@pytest.fixture(scope="module")
def startup():
    return fm.solve(fm.scene("paper-startup", n=20))


@pytest.fixture(scope="module")
def steady():
    return fm.solve(fm.scene("paper", n=20))


def test_snapshots_and_time_dimension(startup):
    """The paper's four times and t = 120, a later one for statement 8."""
    ds = startup
    assert list(ds["time"].values) == pytest.approx([0.00105, 0.0525, 0.105, 105.0, 120.0])
    assert ds["vx"].dims == ("time", "y", "x")
    assert ds.attrs["initial_state"] == "empty"
    assert ds.attrs["steps"] < 200                    # not 10^5 steps of 0.001


def test_reason_is_recorded_per_snapshot(startup):
    ds = startup
    assert list(ds["snapshot_reason"].values) == ["converged"] * 5
    assert np.all(ds["worst_residual"].values <= ds.attrs["tolerance"])
    assert np.all(np.diff(ds["steps_taken"].values) > 0)
    assert ds["steps_taken"].values[-1] == ds.attrs["steps"]
    assert ds.attrs["reason"] == "converged" and ds.attrs["converged"] == 1


def test_relative_change_attribute_names_the_late_snapshots(startup):
    """It compared t = 0.105 with t = 105 when those were the last two."""
    assert list(startup.attrs["relative_change_times"]) == [105.0, 120.0]
    assert startup.attrs["relative_change_last_snapshots"] < 1e-4


def fail_second_step(monkeypatch, monitor_reason=None):
    """The second implicit-Euler step ends 1e3 above the tolerance (and, if given,
    with ``monitor_reason``)."""
    real, calls = transient.implicit_euler_step, []

    def second_step_fails(*args, **kwargs):
        result = real(*args, **kwargs)
        calls.append(1)
        if len(calls) == 2:
            result.residuals = {k: 1e3 * kwargs["tolerance"] for k in result.residuals}
            if monitor_reason is not None:
                result.reason = monitor_reason
        return result

    monkeypatch.setattr(transient, "implicit_euler_step", second_step_fails)


@pytest.mark.parametrize("monitor_reason, expected", [("converged", "not-converged"),
                                                      ("stagnated", "stagnated")])
def test_a_step_that_did_not_converge_marks_its_snapshot_and_all_later(
        monkeypatch, monitor_reason, expected):
    """The reason is computed from the steps (the residuals and the monitor's
    reason), not written as 'converged': the second step here ends with its
    residuals 1e3 above the tolerance."""
    fail_second_step(monkeypatch, monitor_reason)
    ds = fm.solve(fm.scene("paper-startup", n=10, dt=0.01, adaptive_dt=False, t_end=0.03,
                           snapshots=(0.01, 0.02, 0.03)))
    assert list(ds["snapshot_reason"].values) == ["converged", expected, expected]
    assert ds.attrs["reason"] == expected and ds.attrs["converged"] == 0
    assert ds["worst_residual"].values[0] <= 1e-8 < ds["worst_residual"].values[-1]


def test_a_resumed_march_takes_the_same_steps_and_keeps_the_first_failure(monkeypatch):
    """march(resume=) from the checkpoint of the second snapshot: the step
    controller's dt (0.02 there, not the initial 0.01) and the counters carry on,
    so the last snapshot equals the uninterrupted march's (to below the step
    tolerance: the resumed step factorises afresh where the uninterrupted one
    reuses its factorisation as GMRES's preconditioner), and step 2's
    not-converged reason sticks to it."""
    fail_second_step(monkeypatch)
    model = fm.Model(fm.scene("paper-startup", n=10))
    kw = dict(dt=0.01, dt_max=10.0, adaptive_dt=True, tolerance=1e-8, initial="empty")
    checkpoints = []
    states, report = transient.march(model, times=[0.01, 0.02, 0.04], **kw,
                                     on_snapshot=checkpoints.append)
    assert [(c.snapshots_done, c.complete) for c in checkpoints] == [(1, False), (2, False),
                                                                     (3, True)]
    assert checkpoints[1].dt == 0.02 and checkpoints[1].log.reason == "not-converged"
    again, resumed = transient.march(model, times=[0.01, 0.02, 0.04], **kw,
                                     resume=checkpoints[1])
    assert len(checkpoints[1].report.snapshots) == 2            # the march changed a copy
    assert (resumed.steps, resumed.reason) == (report.steps, "not-converged") == (3, report.reason)
    for name in again[-1].fields:
        scale = np.max(np.abs(states[-1][name]))
        np.testing.assert_allclose(again[-1][name], states[-1][name], rtol=0, atol=1e-7 * scale,
                                   err_msg=name)
    with pytest.raises(ValueError, match="not the first of times"):
        transient.march(model, times=[0.01, 0.03, 0.04], **kw, resume=checkpoints[1])


def test_the_pace_is_judged_once_per_window_against_the_budget_left():
    """StepLog.slow_pace with max_steps = 2,000: a window of 20 steps."""
    assert transient.pace_window(2_000) == 20 and transient.pace_window(100_000) == 1_000
    assert transient.pace_window(3) == transient.PACE_MIN_WINDOW
    log = transient.StepLog(tolerance=1e-8, steps=19)
    assert log.slow_pace(0.019, 100.0, 2_000) is None and log.pace_steps == 0   # not full
    log.steps = 20                                # mean dt 1e-3: 99,980 steps, 1,980 left
    message = log.slow_pace(0.02, 100.0, 2_000)
    assert "mean dt of 0.001" in message and "needs 1e+05 more steps" in message
    assert "1980 are left" in message and (log.pace_steps, log.pace_time) == (20, 0.02)
    log.steps = 40                                # mean dt 0.1: 999.6 steps, 1,960 left
    assert log.slow_pace(2.02, 100.0, 2_000) is None
    assert (log.pace_steps, log.pace_time) == (40, 2.02)         # the next window begins


def test_statement_8_holds_on_the_startup(startup, steady):
    verdict = st.statement_8(startup, steady)
    assert verdict.holds, (verdict.failed_checks(), verdict.measured)
    assert verdict.measured["late_snapshot_t"] == 105.0


def test_statement_8_fails_on_a_startup_still_under_way(steady):
    """Late snapshots at t = 0.5 and 1: the crusher is still filling."""
    ds = fm.solve(fm.scene("paper-startup", n=20, t_end=1.0, snapshots=(0.5, 1.0)))
    verdict = st.statement_8(ds, steady)
    assert {"late flow unchanged", "late J unchanged", "late flow at the steady state"} \
        <= set(verdict.failed_checks())
    assert verdict.measured["late_flow_change"] > 1e-3


def test_late_snapshot_matches_steady_solution(startup, steady):
    """Relative max difference below 1e-5 (both solved to residuals 1e-8)."""
    late = startup.isel(time=-1)
    for name in ("vx", "vy", "p", "J"):
        diff = np.nanmax(np.abs(late[name].values - steady[name].values))
        assert diff <= 1e-5 * np.nanmax(np.abs(steady[name].values)), name


def test_vx_appears_first_in_the_funnel(startup):
    """docs/model.md item 8: at t = 0.00105 the horizontal velocity lives in the funnel."""
    early = startup.isel(time=0)
    vx = np.abs(early["vx"])
    assert float(vx.where(early.y < 0.3).max()) > 5 * float(vx.where(early.y > 0.6).max())


def test_fixed_dt_run_from_filled_crusher():
    sc = fm.scene("paper-startup", n=20, adaptive_dt=False, dt=0.01, t_end=0.05,
                  snapshots=(0.02, 0.05), initial="filled")
    ds = fm.solve(sc)
    assert ds.attrs["steps"] == 5 and ds.attrs["largest_dt"] == pytest.approx(0.01)
    J = ds["J"].isel(time=-1).values
    J = J[np.isfinite(J)]
    assert J.min() >= 1 - 1e-9 and J.max() <= 20 + 1e-9


def test_attributes_describe_the_last_snapshot(startup):
    """A consistency check (the attributes are the fields' extremes by definition):
    what it holds is *which* snapshot they describe, so the first snapshot's
    extremes must differ from the last's, or the check could not tell them apart."""
    first, last = startup.isel(time=0), startup.isel(time=-1)
    assert startup.attrs["max_p"] == pytest.approx(float(np.nanmax(last["p"].values)))
    assert startup.attrs["min_J"] == pytest.approx(float(np.nanmin(last["J"].values)))
    assert float(np.nanmax(first["p"].values)) != pytest.approx(startup.attrs["max_p"], rel=1e-3)
    assert float(np.nanmin(first["J"].values)) != pytest.approx(startup.attrs["min_J"], rel=1e-3)


def test_stiff_step_from_a_filled_crusher_is_not_called_a_divergence():
    """A filled start at rest has residual ~1e-17: the first Newton update of a
    step must not trip the growth test (it did, at alpha = 1e3 with fixed dt)."""
    ds = fm.solve(fm.scene("paper-startup", n=10, alpha=1e3, initial="filled",
                           adaptive_dt=False, dt=0.01, t_end=0.1, snapshots=()))
    assert ds.attrs["steps"] == 10 and ds.attrs["largest_dt"] == 0.01
    J = ds["J"].values[np.isfinite(ds["J"].values)]
    assert J.min() >= 1 - 1e-9 and J.max() <= ds.attrs["J0"] + 1e-9
    assert ds["vx"].attrs["long_name"] == "horizontal velocity" and ds["mask"].dims == ("y", "x")


def test_tolerance_below_round_off_stops_a_transient_as_stagnated():
    """Shrinking dt cannot beat round-off: the march stops with 'stagnated'
    instead of quartering dt down to 'diverged-time-step'."""
    sc = fm.scene("paper-startup", n=20, t_end=0.01, snapshots=(), tolerance=1e-17)
    with pytest.raises(fm.SolverDivergedError) as err:
        fm.solve(sc)
    assert err.value.reason == "stagnated"


def nan_above_j10(J, p):
    return np.where(J > 10, np.nan, -1.575 * np.maximum(p, 0.0) * (J - 1.0))


def test_user_law_nan_in_a_transient_is_a_named_stop():
    sc = fm.scene("paper-startup", n=20, t_end=0.01, snapshots=(), initial="filled",
                  grinding=nan_above_j10)
    with pytest.raises(fm.SolverDivergedError) as err:
        fm.solve(sc)
    assert err.value.reason == "diverged-law" and "nan_above_j10" in str(err.value)
