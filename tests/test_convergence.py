"""Stop criteria and divergence detection are explicit and named."""

import math

import pytest

import fipymodel as fm
from fipymodel.solvers.convergence import (STAGNATION_LEVEL, Monitor, SolverDivergedError,
                                   SolverNotConvergedError, SolverStagnatedError)


def make_monitor(**kw):
    return Monitor(tolerances={"momentum": 1e-8}, **kw)


def test_converged_reason():
    m = make_monitor()
    assert not m.check(0, {"momentum": 1.0})
    assert m.check(1, {"momentum": 1e-9})
    assert m.reason == "converged"


def test_nan_is_divergence_with_iteration_and_residuals():
    m = make_monitor()
    m.check(0, {"momentum": 1.0})
    with pytest.raises(SolverDivergedError) as err:
        m.check(7, {"momentum": math.nan})
    assert err.value.reason == "diverged-nan" and err.value.iteration == 7
    assert "momentum" in str(err.value) and "Hint" in str(err.value)


def test_growth_by_orders_of_magnitude_is_divergence():
    m = make_monitor(growth_limit=1e3)
    m.check(0, {"momentum": 1e-2})
    m.check(1, {"momentum": 1e-4})
    m.check(2, {"momentum": 1e-2})                    # 100x: a setback, not divergence
    with pytest.raises(SolverDivergedError, match="grew") as err:
        m.check(3, {"momentum": 0.5})
    assert err.value.reason == "diverged-growth"


def test_rise_from_below_the_floor_is_not_divergence():
    m = make_monitor()
    m.check(0, {"momentum": 0.0})
    assert not m.check(1, {"momentum": 1e-3})


def test_iteration_limit_raises_with_reason():
    sc = fm.scene("funnel-newtonian", n=20, inertia=True, eta0=0.1, solver="simplec",
                  max_iterations=3)
    with pytest.raises(SolverNotConvergedError) as err:
        fm.solve(sc)
    assert err.value.reason == "max-iterations" and err.value.iteration == 3


def test_stall_at_round_off_is_stagnation():
    """Below STAGNATION_LEVEL (100 eps) a worst residual that does not halve within the
    window is round-off: a named stop, not hundreds of useless iterations."""
    m = Monitor(tolerances={"momentum": 1e-20})
    with pytest.raises(SolverStagnatedError) as err:
        for it, value in enumerate([1e-3, 1e-9, 1.2e-16, 1.1e-16, 1.0e-16, 9e-17, 9.5e-17, 8e-17]):
            m.check(it, {"momentum": value})
    assert err.value.reason == m.reason == "stagnated" and err.value.iteration == 7
    assert isinstance(err.value, SolverNotConvergedError) and "1e-20" in str(err.value)


def test_slow_progress_above_round_off_or_halving_is_not_stagnation():
    m = Monitor(tolerances={"momentum": 1e-20})
    for it in range(12):                       # steady 1 % per iteration, but at 1e-10
        assert not m.check(it, {"momentum": 1e-10 * 0.99 ** it})
    m = Monitor(tolerances={"momentum": 1e-20})
    for it in range(12):                       # at round-off, but halving every 4 iterations
        assert not m.check(it, {"momentum": 1e-15 * 0.5 ** (it / 4)})


def test_tolerance_below_double_precision_stops_stagnated():
    """Paper scene, n = 20: the scale-free residuals bottom out at 1e-16 (about eps / 2),
    reached after 13 Newton iterations; tolerance 1e-15 is still met there, 1e-17 never.
    The stop comes 5 iterations later (measured: iteration 19), far from max_iterations."""
    with pytest.raises(SolverStagnatedError) as err:
        fm.solve(fm.scene("paper", n=20, tolerance=1e-17))
    assert err.value.reason == "stagnated" and err.value.iteration <= 25
    assert max(err.value.residuals.values()) < STAGNATION_LEVEL
    ds = fm.solve(fm.scene("paper", n=20, tolerance=1e-15))
    assert ds.attrs["reason"] == "converged" and ds.attrs["iterations"] <= 15


def test_stagnated_run_exits_non_zero(capsys):
    from fipymodel.cli import main
    assert main(["run", "paper", "--n", "20", "--set", "tolerance=1e-17", "--quiet"]) == 3
    assert "stagnated" in capsys.readouterr().err


def test_non_finite_trial_step_is_rejected_halved_and_counted(monkeypatch):
    """Overflow is expected only where a trial step is evaluated: there it raises, the
    step is halved, and the result counts it (nothing silenced around the whole solve)."""
    import numpy as np
    import fipymodel.solvers.newton as coupled
    real, calls = coupled.assemble, []

    def first_trial_overflows(model, state, ctx, **kw):
        calls.append(1)
        if len(calls) == 2:                    # call 1: the first guess; 2: the full step
            np.exp(np.array([1e3]))
        return real(model, state, ctx, **kw)

    monkeypatch.setattr(coupled, "assemble", first_trial_overflows)
    ds = fm.solve(fm.scene("paper", n=20))
    assert ds.attrs["converged"] == 1 and ds.attrs["nonfinite_trial_steps"] == 1
    assert ds.attrs["damped_steps"] == 1


def test_a_newton_solve_that_makes_no_progress_is_stopped_as_stalled():
    """stall_window = 30: a worst residual that has not fallen to half its best before
    the last 30 iterations stops the solve as diverged-stalled, at the first iteration
    where that holds (30: iterations 1-30 against iteration 0's 1.0; the compressible
    channel of test_compressible's lubrication test wandered at 1.0 for 200 Newton
    iterations from rest, and is now retried from a pseudo-transient start); a slow but
    steady fall (0.97 per iteration: 0.40 in 30) does not stop."""
    m = make_monitor(stall_window=30)
    m.check(0, {"momentum": 1.0})
    m.check(1, {"momentum": 0.6})
    with pytest.raises(SolverDivergedError, match="not fallen below 5.00e-01") as err:
        for it in range(2, 40):
            m.check(it, {"momentum": 0.7 - 1e-3 * it})
    assert err.value.reason == "diverged-stalled" and err.value.iteration == 30
    slow = make_monitor(stall_window=30)
    for it in range(200):
        assert not slow.check(it, {"momentum": 0.97 ** it})
    assert not make_monitor().check(0, {"momentum": 1.0})       # off by default

