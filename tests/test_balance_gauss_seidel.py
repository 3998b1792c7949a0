"""The other balances' preconditioner (linear.BalanceGaussSeidel): one LU per balance,
forward Gauss-Seidel over the balances; exact on a block lower triangular matrix, and
what it leaves out is exactly the blocks above the diagonal."""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

import fipymodel as fm
from fipymodel.balances.base import StepContext
from fipymodel.solvers.linear import BalanceGaussSeidel, DirectSolver, face_neighbour_part
from fipymodel.solvers.linear_strategy import DirectStrategy
from fipymodel.solvers.newton_system import assemble
from fipymodel.solvers.report import Timings

SIZES = (30, 20, 25)


def block_matrix(rng, upper: bool) -> sp.csr_matrix:
    """Three diagonally dominant balances, coupled below the diagonal (and above it
    when ``upper``)."""
    grid = [[None] * 3 for _ in SIZES]
    for f, m in enumerate(SIZES):
        for g, k in enumerate(SIZES):
            if f == g:
                grid[f][g] = sp.random(m, m, density=0.2, random_state=rng) + 5 * sp.eye(m)
            elif g < f or upper:
                grid[f][g] = sp.random(m, k, density=0.1, random_state=rng)
    return sp.bmat(grid, format="csr")


def test_exact_on_a_block_lower_triangular_matrix():
    """Forward substitution over the balances: a block Jacobi (the lower blocks left
    out) would be off by the lower blocks' products, far above round-off."""
    rng = np.random.default_rng(1)
    A = block_matrix(rng, upper=False)
    r = rng.standard_normal(A.shape[0])
    exact = spla.spsolve(A.tocsc(), r)
    # a cell order given for the 30-unknown block (NATURAL LU on it), COLAMD elsewhere
    for ordering in (None, rng.permutation(30)):
        y = BalanceGaussSeidel(A, SIZES, ordering).solve(r)
        assert np.abs(y - exact).max() <= 1e-12 * np.abs(exact).max()


def test_what_it_leaves_out_is_the_blocks_above_the_diagonal():
    """A y - r = U y, U the blocks above the diagonal: nothing else is approximated."""
    rng = np.random.default_rng(2)
    A = block_matrix(rng, upper=True)
    r = rng.standard_normal(A.shape[0])
    y = BalanceGaussSeidel(A, SIZES).solve(r)
    bounds = np.concatenate([[0], np.cumsum(SIZES)])
    block_of = np.searchsorted(bounds, np.arange(A.shape[0]), side="right") - 1
    coo = A.tocoo()
    above = block_of[coo.col] > block_of[coo.row]
    U = sp.csr_matrix((coo.data[above], (coo.row[above], coo.col[above])), shape=A.shape)
    assert np.abs(U @ y).max() > 1e-3 * np.abs(r).max()          # the test can fail
    assert np.abs(A @ y - r - U @ y).max() <= 1e-12 * np.abs(r).max()
    whole = BalanceGaussSeidel(A).solve(r)                       # one block: the whole LU
    assert np.abs(A @ whole - r).max() <= 1e-12 * np.abs(r).max()


def test_block_sizes_that_do_not_add_up_are_refused():
    A = block_matrix(np.random.default_rng(3), upper=False)
    with pytest.raises(ValueError, match=r"block sizes \[30, 20\] do not add up to 75"):
        BalanceGaussSeidel(A, (30, 20))


def test_the_preconditioned_correction_solves_the_whole_system():
    """paper-thermal n = 20 near its answer (J and T: two balances, the J rows reach T
    through the viscosity): GMRES with the per-balance preconditioner meets its promise
    on the whole Jacobian, |A c - b| <= 1e-10 |b| (right-preconditioned: the residual
    is the true one; measured 6.0e-11), and so lies near the LU solve of the whole
    Jacobian (measured: J 1.3e-8 of its largest, the others below 2.1e-9)."""
    model = fm.Model(fm.scene("paper-thermal", n=20))
    state, _ = fm.solve_steady(fm.Model(fm.scene("paper-thermal", n=20, tolerance=1e-3)))
    system = assemble(model, state.copy(), StepContext())
    A, b = system.matrix().tocsc(), system.vector()
    exact = system.by_name(spla.spsolve(A, b))
    strategy = DirectStrategy(DirectSolver(reuse=True))
    correction = assemble(model, state.copy(), StepContext()).correction(strategy, Timings(),
                                                                         rtol=1e-10)
    assert list(strategy.solver.attempts) == ["2 compact factorisation: solved"]
    cols, _ = system.columns()
    c = np.concatenate([correction[name] for name in cols])
    assert np.linalg.norm(A @ c - b) <= 1e-10 * np.linalg.norm(b)
    for name in cols:
        assert np.abs(correction[name] - exact[name]).max() <= 1e-7 * np.abs(exact[name]).max()


def test_the_balance_lus_hold_the_face_neighbours_only():
    """paper-thermal n = 20 at its answer: the T rows reach two cells on (13 cells
    instead of 5: the face fluxes' viscosity), the J rows do not.  With the cells'
    coordinates each block is factorised without the couplings between cells that share
    no face: the T block's LU holds 9,536 entries instead of 32,778 (measured), the J
    block's is unchanged, and what the T rows then leave out is exactly the dropped
    couplings' product, (T - T_near) y_T; those couplings are below 1e-5 of their row's
    diagonal (measured 3.5e-6), so one solve leaves the T rows a residual 3e-6 of r."""
    model = fm.Model(fm.scene("paper-thermal", n=20))
    state, _ = fm.solve_steady(model)
    bs, *_ = assemble(model, state.copy(), StepContext()).block_system()
    _, _, A, _ = bs.coupling
    A = sp.csr_matrix(A)
    m, ij = bs.other_sizes[0], bs.cells_ij
    T = A[m:, m:]
    near = face_neighbour_part(T, ij)
    coo = T.tocoo()
    beside = np.abs(ij[coo.row] - ij[coo.col]).sum(axis=1) <= 1
    assert near.nnz == beside.sum() < coo.nnz / 2                 # the T rows do reach on
    assert np.array_equal(near.toarray(), np.where(
        np.abs(ij[:, None] - ij[None, :]).sum(axis=2) <= 1, T.toarray(), 0.0))
    far = ~beside
    assert np.all(np.abs(coo.data[far]) <= 1e-5 * np.abs(T.diagonal()[coo.row[far]]))
    order = DirectStrategy()._balance_order(bs)
    whole = BalanceGaussSeidel(A, bs.other_sizes, order)
    compact = BalanceGaussSeidel(A, bs.other_sizes, order, ij)
    entries = [[lu.lu.L.nnz + lu.lu.U.nnz for lu in g.factors] for g in (whole, compact)]
    assert entries[1][0] == entries[0][0] and entries[1][1] < entries[0][1] / 2
    r = np.random.default_rng(4).standard_normal(A.shape[0])
    y = compact.solve(r)
    left_out = (T - near) @ y[m:]
    assert np.abs(left_out).max() > 1e-9 * np.abs(r).max()      # the test can fail
    assert np.abs((A @ y - r)[m:] - left_out).max() <= 1e-12 * np.abs(r).max()
