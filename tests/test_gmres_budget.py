"""GMRES with an iteration budget (``linear.budgeted_gmres``), and the kept
factorisation's convergence-rate test (``DirectSolver.count_krylov``).

SciPy's GMRES is left-preconditioned: a restart cycle ends when the
*preconditioned* residual reaches ``rtol``, and the true residual can still be
far above it.  The project's GMRES (``krylov.gmres``) is right-preconditioned:
the residual it stops on is the true one, so one cycle within the budget
either reaches ``rtol`` or fails for a reason of the system, not of the
measure.
"""

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

import fipymodel as fm
from fipymodel.solvers.linear import (REFRESH_FACTOR, REFRESH_FLOOR, REFRESH_MIN, DirectSolver,
                                      budgeted_gmres)


def _badly_scaled_preconditioner(n=100):
    """A = I, M = diag(w): half the rows weighted 1, half 1e-6 (each within 1 %).

    ``|M r|`` then hardly sees the second half's residual: a left-preconditioned
    cycle stops with those rows unresolved."""
    rng = np.random.default_rng(0)
    w = np.where(np.arange(n) < n // 2, 1.0, 1e-6) * (1 + 1e-2 * rng.uniform(-1, 1, n))
    return sp.identity(n, format="csr"), (lambda r: w * r), np.ones(n)


def test_the_residual_gmres_stops_on_is_the_true_one():
    A, M, b = _badly_scaled_preconditioner()
    x, info = spla.gmres(A, b, M=spla.LinearOperator(A.shape, matvec=M), rtol=1e-8, atol=0.0,
                         restart=40, maxiter=1)
    one_cycle = np.linalg.norm(A @ x - b) / np.linalg.norm(b)
    assert info != 0 and one_cycle > 1e-4            # measured 4.4e-3: SciPy's cycle fails
    y, iterations = budgeted_gmres(lambda v: A @ v, M, b, rtol=1e-8, limit=40)
    assert y is not None and iterations <= 40
    assert np.linalg.norm(A @ y - b) <= 1e-8 * np.linalg.norm(b)


def test_the_budget_stops_gmres():
    """A diagonal of 50 distinct values needs 50 iterations without a preconditioner."""
    A = sp.diags(np.linspace(1.0, 100.0, 50)).tocsr()
    b = np.ones(50)
    y, iterations = budgeted_gmres(lambda v: A @ v, lambda r: r, b, rtol=1e-12, limit=5)
    assert y is None and iterations == 5
    y, iterations = budgeted_gmres(lambda v: A @ v, lambda r: r, b, rtol=1e-12, limit=60)
    assert y is not None and np.linalg.norm(A @ y - b) <= 1e-12 * np.linalg.norm(b)


def test_gmres_from_a_first_guess_keeps_its_residual_relative_to_b():
    """x0 near the answer: GMRES measures |b - A x| / |b|, not against |b - A x0|."""
    A = sp.diags(np.linspace(1.0, 100.0, 50)).tocsr()
    b = np.ones(50)
    exact = b / A.diagonal()
    y, iterations = budgeted_gmres(lambda v: A @ v, lambda r: r, b, rtol=1e-3, limit=60,
                                   x0=exact * (1 + 1e-4))
    assert y is not None and iterations == 0          # x0 is already within rtol


def test_the_startup_keeps_its_factorisation():
    """paper-startup n = 20 to t = 0.105: the kept factorisation serves the march."""
    ds = fm.solve(fm.scene("paper-startup", n=20, t_end=0.105, snapshots=(0.0525, 0.105)))
    assert ds.attrs["reason"] == "converged"
    assert ds.attrs["linear_factorizations"] <= 3, ds.attrs["linear_factorizations"]


def test_a_slow_gmres_marks_the_kept_factorisation_stale():
    """The convergence-rate test: the first solve after a factorisation sets the
    rate (iterations per decade of rtol); one REFRESH_FACTOR times slower, and above
    REFRESH_MIN iterations, makes the next system factorise afresh."""
    solver = DirectSolver(reuse=True)
    A = sp.csc_matrix(sp.diags(np.linspace(1.0, 2.0, 50)))
    solver.factorize(A)
    assert solver.has_factorization
    solver.count_krylov(14, 1e-10)                  # fresh: 1.4 per decade
    solver.count_krylov(27, 1e-10)                  # 2.7 < 2 x 1.5 (the floor): kept
    assert solver.has_factorization
    solver.count_krylov(31, 1e-10)                  # 3.1 > 3: stale
    assert not solver.has_factorization
    solver.factorize(A)                             # a fresh factorisation clears it
    assert solver.has_factorization
    solver.count_krylov(5, 1e-3)                    # fresh: 1.7 per decade
    solver.count_krylov(REFRESH_MIN, 1e-3)          # 3.3 per decade, but only REFRESH_MIN
    assert solver.has_factorization
    solver.count_krylov(REFRESH_MIN + 1, 1e-3)
    assert not solver.has_factorization
    assert solver.krylov_iterations == 14 + 27 + 31 + 5 + 2 * REFRESH_MIN + 1
    assert REFRESH_FACTOR == 2.0 and REFRESH_FLOOR == 1.5


def test_a_stale_factorisation_is_not_used_by_solve():
    """DirectSolver.solve with a stale kept factorisation factorises the new matrix."""
    solver = DirectSolver(reuse=True)
    A = sp.csc_matrix(sp.diags(np.linspace(1.0, 2.0, 50)) + sp.eye(50, k=1) * 0.1)
    b = np.ones(50)
    x = solver.solve(b, A)
    assert solver.factorizations == 1
    solver.solve(b, A)                              # the kept one serves: GMRES
    assert solver.factorizations == 1
    solver.refresh_due = True
    y = solver.solve(b, A)
    assert solver.factorizations == 2
    assert np.allclose(A @ x, b) and np.allclose(A @ y, b)
