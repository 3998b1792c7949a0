"""The full Jacobian's Newton step with the compact Jacobian's factorisation as GMRES's
preconditioner (balances/flow.py, solvers/linear_strategy.py): the preconditioner is
exactly the compact Jacobian, the step is the full one's, and a failing GMRES falls back
to factorising the full Jacobian."""

import numpy as np
import pytest

import fipymodel as fm
import fipymodel.solvers.linear_strategy as linear_strategy
from fipymodel.balances.base import StepContext
from fipymodel.solvers.linear import DirectSolver
from fipymodel.solvers.newton_system import assemble
from fipymodel.solvers.report import Timings

N = 30


@pytest.fixture(scope="module")
def start():
    """A first guess of paper at n = 30: the n = 20 answer, interpolated (as grid
    sequencing starts the fine level)."""
    from fipymodel.solvers.sequencing import interpolate_state
    coarse = fm.Model(fm.scene("paper", n=20))
    state, _ = fm.solve_steady(coarse)
    fine = fm.Model(fm.scene("paper", n=N, jacobian="full"))
    return fine, interpolate_state(coarse, state, fine)


def flow_matrices(model, state):
    return assemble(model, state.copy(), StepContext()).flow_matrices()


def test_the_preconditioner_is_the_compact_jacobian(start):
    """Same state: the full model's preconditioner blocks equal the compact model's
    Jacobian (to round-off), and differ from the full Jacobian in the pressure columns
    only."""
    full, state = start
    compact = fm.Model(fm.scene("paper", n=N, jacobian="compact"))
    K, P = flow_matrices(full, state)
    Kc, none = flow_matrices(compact, state)
    assert none is None                            # the compact Jacobian needs no stand-in
    assert abs(P - Kc).max() <= 1e-12 * abs(Kc).max()
    nc = full.disc.nc
    difference = (K - P).tocsc()
    assert abs(difference[:, :2 * nc]).max() == 0                    # velocity columns equal
    assert abs(difference[:, 2 * nc:]).max() > 1e-3 * abs(K).max()  # pressure columns not
    # and it is sparser (measured: 36,794 against 45,794 entries)
    assert P.nnz < 0.85 * K.nnz


def test_the_step_is_the_full_jacobians_newton_step(start):
    """The correction with the compact factorisation (GMRES to 1e-10) equals the one
    with the full K factorised (reuse=False) to 1e-8 of its size; one factorisation, of
    the compact matrix (fewer entries in L + U than the full one's).  Measured: 3.4e-10
    (p); L + U 255,454 against 486,062 entries; the bound: GMRES's 1e-10 times the
    Jacobian's error amplification (test_iterative.py: <= 50), with room."""
    full, state = start
    system = assemble(full, state.copy(), StepContext())
    solver = DirectSolver(backend="superlu", reuse=True)
    correction = system.correction(solver, Timings(), rtol=1e-10)
    assert solver.factorizations == 1 and solver.krylov_iterations > 0
    compact_fill = solver.factor_entries
    exact_solver = DirectSolver(backend="superlu", reuse=False)
    exact = assemble(full, state.copy(), StepContext()).correction(exact_solver, Timings())
    assert exact_solver.factorizations == 1      # of the full K (J joins by block GMRES)
    full_fill = exact_solver.factor_entries
    assert compact_fill < 0.8 * full_fill
    for name in ("vx", "vy", "p", "J"):
        scale = np.abs(exact[name]).max()
        assert np.abs(correction[name] - exact[name]).max() <= 1e-8 * scale, name


def test_a_failing_gmres_with_the_compact_factorisation_factorises_the_full_jacobian(
        start, monkeypatch):
    """The first block GMRES (on the compact factorisation) made to fail: the full
    Jacobian is factorised next (2 factorisations) and the step is the exact one."""
    full, state = start
    original = linear_strategy.block_gauss_seidel_gmres
    calls = []

    def failing_first(*args, **kwargs):
        calls.append(kwargs.get("first_flow") is not None)
        return (None, 0) if len(calls) == 1 else original(*args, **kwargs)

    monkeypatch.setattr(linear_strategy, "block_gauss_seidel_gmres", failing_first)
    solver = DirectSolver(backend="superlu", reuse=True)
    correction = assemble(full, state.copy(), StepContext()).correction(solver, Timings(),
                                                                        rtol=1e-10)
    assert calls == [False, True] and solver.factorizations == 2
    monkeypatch.setattr(linear_strategy, "block_gauss_seidel_gmres", original)
    exact = assemble(full, state.copy(), StepContext()).correction(
        DirectSolver(backend="superlu", reuse=False), Timings())
    for name in ("vx", "vy", "p", "J"):
        assert np.abs(correction[name] - exact[name]).max() <= 1e-8 * np.abs(exact[name]).max()


def test_without_reuse_the_full_jacobian_is_factorised():
    """A solver that keeps nothing (reuse=False) solves directly: no stand-in, no GMRES."""
    model = fm.Model(fm.scene("funnel-newtonian", n=20))
    system = assemble(model, model.initial_state(), StepContext())
    solver = DirectSolver(backend="superlu", reuse=False)
    system.correction(solver, Timings())
    assert solver.factorizations == 1 and solver.krylov_iterations == 0


def test_auto_factorises_with_superlu_even_where_pardiso_is_installed(monkeypatch):
    """With the compact preconditioner SuperLU is the faster direct solver here (paper
    n = 200: 8.9 s against PARDISO's 14.9 s; README "Speed"), so ``auto`` never takes
    PARDISO; by name it still does."""
    import scipy.sparse as sp
    import fipymodel.solvers.linear as linear
    monkeypatch.setattr(linear, "available_backends", lambda: ("superlu", "pardiso"))
    solver = DirectSolver(backend="auto")
    solver.factorize(sp.diags([-1.0, 4.0, -1.0], [-1, 0, 1], shape=(70_000, 70_000), format="csc"))
    assert solver.used_backend == "superlu"
