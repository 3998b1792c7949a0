"""Pseudo-transient continuation: its end point lies in Newton's basin, and a
diverged cold start is retried from it."""

import numpy as np
import pytest

import fipymodel as fm
from fipymodel.solvers.continuation import pseudo_transient_start
from fipymodel.solvers.convergence import SolverDivergedError


def test_march_ends_near_the_steady_state_and_newton_finishes_quickly():
    model = fm.Model(fm.scene("paper", n=20))
    start, info = pseudo_transient_start(model)
    assert info.steps >= 5 and info.last_change < 1e-3
    steady, ref = fm.solve_steady(fm.Model(fm.scene("paper", n=20)))
    state, newton = fm.solve_steady(model, state=start)
    assert newton.reason == "converged" and newton.iterations <= ref.iterations
    assert np.max(np.abs(state["J"] - steady["J"])) < 1e-6 * model.scene.J0


def test_diverged_cold_start_is_retried_from_the_continuation(monkeypatch):
    import fipymodel.solvers.steady as solve_module
    real = solve_module.solve_newton
    calls = []

    def first_call_diverges(model, state=None, **kw):
        calls.append(state is None)
        if len(calls) == 1:
            raise SolverDivergedError("diverged-growth", 3, {"momentum": 1.0}, "test")
        return real(model, state, **kw)

    monkeypatch.setattr(solve_module, "solve_newton", first_call_diverges)
    ds = fm.solve(fm.scene("paper", n=20, grid_sequencing=False))
    assert ds.attrs["reason"] == "converged" and ds.attrs["cold_start_failure"] == "diverged-growth"
    assert ds.attrs["continuation_steps"] >= 1 and calls == [True, False]
    calls.clear()
    with pytest.raises(SolverDivergedError):
        fm.solve(fm.scene("paper", n=20, grid_sequencing=False, continuation=False))
