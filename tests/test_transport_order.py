"""The order of a transport block along the flow (``solvers/transport_order.py``)."""

import numpy as np
import pytest
import scipy.sparse as sp

import fipymodel as fm
from fipymodel.balances.base import StepContext
from fipymodel.solvers import linear
from fipymodel.solvers.newton_system import assemble
from fipymodel.solvers.transport_order import LARGEST_LOOP, transport_order


def _permuted(A, order):
    return sp.csr_matrix(A)[order][:, order]


def _block(name, n=20, row=0):
    """The block of the other balances' rows ``row`` (0: J) at the steady answer."""
    model = fm.Model(fm.scene(name, n=n))
    state, report = fm.solve_steady(model)
    assert report.converged
    system, _, _, _ = assemble(model, state, StepContext()).block_system()
    A = sp.csr_matrix(system.coupling[2])
    size = system.other_sizes[row]
    return A[row * size:(row + 1) * size, row * size:(row + 1) * size]


def test_the_paper_J_block_is_lower_triangular_along_the_flow_and_its_LU_has_no_fill():
    """The J equation is upwind transport with a sink, no diffusion: in the order along
    the flow each cell's row reaches only cells before it (no entry above the diagonal),
    and SuperLU factorises it as L = I, U = A: exactly nnz(A) + n entries in L + U
    (the nested-dissection order of the same block: 3477 entries, 2.5 times as many,
    at n = 20; at n = 200 0.87 M against 0.14 M)."""
    A = _block("paper")
    order = transport_order(A)
    assert order is not None and sorted(order) == list(range(A.shape[0]))
    P = _permuted(A, order)
    assert sp.triu(P, 1).nnz == 0 and sp.tril(P, -1).nnz > A.shape[0]
    solver = linear.DirectSolver(diag_pivot_thresh=linear.BALANCE_PIVOT, ordering=order)
    solver.factorize(A)
    assert solver.factor_entries == A.nnz + A.shape[0]
    b = np.random.default_rng(1).standard_normal(A.shape[0])
    assert np.linalg.norm(A @ solver.direct(b) - b) <= 1e-13 * np.linalg.norm(b)


def test_a_block_with_diffusion_has_no_order_along_the_flow():
    """Conduction couples every cell of the T block both ways: one strongly connected
    component of all cells, so the caller keeps its nested-dissection order."""
    assert transport_order(_block("paper-thermal", row=1)) is None


def test_a_loop_is_numbered_together_and_a_large_one_refuses_the_order():
    """A chain of 400 cells, each fed by the one before, with cells 100-101 feeding each
    other (a recirculation of 2 cells): the two come together and every other entry lies
    below the diagonal.  A loop through 1 % of the cells or fewer is taken; one through more is
    not (its LU would fill like a banded matrix)."""
    n = 400
    A = sp.lil_matrix(sp.eye(n) * 2.0)
    for i in range(1, n):
        A[i, i - 1] = -1.0
    A[100, 101] = -0.5                        # 101 feeds 100 back: a loop {100, 101}
    order = transport_order(A)
    assert order is not None
    where = np.argsort(order)
    assert abs(where[100] - where[101]) == 1
    P = _permuted(A, order)
    assert sp.triu(P, 1).nnz == 1             # the loop's own entry
    looped = A.copy()
    big = int(LARGEST_LOOP * n) + 1            # a loop through more than 1 % of the cells
    looped[0, big] = -0.5
    assert transport_order(looped) is None
    looped = A.copy()
    looped[0, int(LARGEST_LOOP * n) - 1] = -0.5     # 1 % exactly
    assert transport_order(looped) is not None


@pytest.mark.parametrize("sizes", [None, (36,), (18, 18)])
def test_balance_gauss_seidel_with_a_transport_block_is_exact_on_a_lower_triangular_system(sizes):
    """BalanceGaussSeidel orders each block along the flow where it can: on a block lower
    triangular matrix of two upwind chains its solve is exact whatever the blocks."""
    rng = np.random.default_rng(0)
    n = 36
    A = sp.lil_matrix(sp.diags(2.0 + rng.random(n)))
    for i in range(1, n):
        if i != 18:
            A[i, i - 1] = -rng.random()
    A[30, 5] = -0.3                           # the second block reads the first
    A = sp.csr_matrix(A)
    r = rng.standard_normal(n)
    y = linear.BalanceGaussSeidel(A, sizes).solve(r)
    assert np.linalg.norm(A @ y - r) <= 1e-13 * np.linalg.norm(r)
