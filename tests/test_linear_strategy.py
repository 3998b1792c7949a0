"""The linear strategy (solvers/linear_strategy.py): its attempts are tried in their
numbered order, each tried one is tallied with its outcome, and the result file says
which path every correction took."""

import numpy as np
import pytest

import fipymodel as fm
import fipymodel.solvers.linear_strategy as linear_strategy
from fipymodel.balances.base import StepContext
from fipymodel.solvers.linear import DirectSolver
from fipymodel.solvers.linear_strategy import (DirectStrategy, IterativeStrategy, as_strategy,
                                               make_strategy)
from fipymodel.solvers.newton_system import assemble
from fipymodel.solvers.report import Timings, attempts_from_text

SOLVED = ("solved", "solved exactly", "the other balances segregated", "converged after")


def successes(attempts: dict) -> int:
    return sum(count for key, count in attempts.items()
               if key.split(": ", 1)[1].startswith(SOLVED))


def test_every_correction_is_tallied_once_by_the_attempt_that_solved_it():
    """paper n = 20 on one level: the first correction factorises the compact Jacobian
    (attempt 2: no factorisation is kept yet), the later ones reuse it (attempt 1)."""
    ds = fm.solve(fm.scene("paper", n=20, grid_sequencing=False))
    attempts = attempts_from_text(ds.attrs["linear_attempts"])
    assert successes(attempts) == ds.attrs["iterations"]
    assert attempts.get("2 compact factorisation: solved", 0) >= 1
    assert attempts["1 kept factorisation: solved"] >= ds.attrs["iterations"] - 3
    assert all(key[0] in "12345" for key in attempts)
    text = ds.attrs["linear_attempts"]
    assert text.index("1 kept") < text.index("2 compact")          # in their numbered order


def test_a_failed_attempt_is_tallied_and_the_next_one_solves(monkeypatch):
    """The block GMRES made to fail on the compact factorisation: attempt 2 is tallied
    as failed, attempt 3 (the full factorisation) solves, and the correction equals the
    exact one (reuse=False) to GMRES's tolerance."""
    model = fm.Model(fm.scene("paper", n=20))
    state, _ = fm.solve_steady(fm.Model(fm.scene("paper", n=20, tolerance=1e-3)))
    original = linear_strategy.block_gauss_seidel_gmres
    calls = []

    def failing_first(*args, **kwargs):
        calls.append(1)
        return (None, 7) if len(calls) == 1 else original(*args, **kwargs)

    monkeypatch.setattr(linear_strategy, "block_gauss_seidel_gmres", failing_first)
    strategy = DirectStrategy(DirectSolver(reuse=True))
    correction = assemble(model, state.copy(), StepContext()).correction(strategy, Timings(),
                                                                         rtol=1e-10)
    assert strategy.solver.attempts == {"2 compact factorisation: failed after 7 GMRES "
                                        "iterations": 1, "3 full factorisation: solved": 1}
    monkeypatch.setattr(linear_strategy, "block_gauss_seidel_gmres", original)
    exact = assemble(model, state.copy(), StepContext()).correction(DirectSolver(), Timings())
    for name in ("vx", "vy", "p", "J"):
        assert np.abs(correction[name] - exact[name]).max() <= 1e-8 * np.abs(exact[name]).max()


def test_without_reuse_only_the_full_factorisation_is_tried():
    model = fm.Model(fm.scene("funnel-newtonian", n=20))
    strategy = DirectStrategy(DirectSolver(reuse=False))
    assemble(model, model.initial_state(), StepContext()).correction(strategy, Timings())
    assert strategy.solver.attempts == {"3 full factorisation: solved exactly": 1}


def test_a_bare_solver_is_wrapped_and_a_strategy_is_kept():
    solver = DirectSolver()
    assert isinstance(as_strategy(solver), DirectStrategy) and as_strategy(solver).solver is solver
    strategy = make_strategy("superlu", cells=100, closed=False)
    assert as_strategy(strategy) is strategy


def test_the_iterative_strategy_tallies_gmres_and_its_reason():
    pytest.importorskip("pyamg")
    ds = fm.solve(fm.scene("paper", n=20, linear_solver="iterative", grid_sequencing=False))
    attempts = attempts_from_text(ds.attrs["linear_attempts"])
    assert successes(attempts) == ds.attrs["iterations"]
    assert all(key.startswith(("1 AMG GMRES: converged after", "2 AMG GMRES, flow only:"))
               for key in attempts)
    assert isinstance(make_strategy("iterative", cells=100, closed=False), IterativeStrategy)
