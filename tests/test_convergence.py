"""Stop criteria and divergence detection are explicit and named."""

import math

import pytest

import fipymodel as fm
from fipymodel.convergence import Monitor, SolverDivergedError, SolverNotConvergedError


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
