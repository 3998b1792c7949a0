"""The nested-dissection ordering of the flow unknowns (geometry/ordering.py): its bands
separate the Jacobian, it is a permutation, it changes the LU's fill and not the answer."""

import numpy as np
import pytest
import scipy.sparse as sp

import fipymodel as fm
from fipymodel.balances.base import StepContext
from fipymodel.geometry.ordering import bisect, nested_dissection, unknown_ordering
from fipymodel.solvers.linear import DirectSolver
from fipymodel.solvers.newton_system import assemble


def flow_jacobian(scene):
    """The flow block K of the Newton system at a converged state, and the model."""
    model = fm.Model(scene)
    state, _ = fm.solve_steady(model)
    return assemble(model, state, StepContext(), coupled=False).matrix(), model


def cell_coordinates(model):
    grid = model.disc.grid
    return np.stack([grid.cell_index % grid.nx, grid.cell_index // grid.nx], axis=1)


def couplings_across(K, model, width):
    """Entries of K between the two halves of the first bisection with a band ``width`` wide."""
    nc = model.disc.nc
    low, high, _ = bisect(cell_coordinates(model), width)
    rows = np.concatenate([np.flatnonzero(low) + f * nc for f in range(3)])
    cols = np.concatenate([np.flatnonzero(high) + f * nc for f in range(3)])
    block = sp.csr_matrix(K)[rows][:, cols]
    block.eliminate_zeros()
    return block.nnz + sp.csr_matrix(K)[cols][:, rows].count_nonzero()


@pytest.mark.parametrize("name, jacobian", [("paper", "full"), ("paper", "compact"),
                                            ("paper-micropolar", "full")])
def test_a_band_as_wide_as_the_stencil_separates_the_halves(name, jacobian):
    """The flow balance's band width (2 cells for the full Rhie-Chow Jacobian, 1 for the
    compact one) leaves no entry between the halves; one cell less does (the full
    Jacobian's averaged gradients reach two cells; the compact one still couples
    neighbours)."""
    K, model = flow_jacobian(fm.scene(name, n=20, jacobian=jacobian))
    width = 1 if jacobian == "compact" else 2
    assert model.flow.jacobian_reach[0] == width
    assert couplings_across(K, model, width) == 0
    assert couplings_across(K, model, width - 1) > 0      # (a band of 0 cells: neighbours)


def test_the_order_is_a_permutation_with_each_cells_unknowns_together():
    ij = np.array([(i, j) for j in range(7) for i in range(11) if (i - 5) ** 2 + j < 30])
    cells = nested_dissection(ij, width=2, leaf=4)
    assert sorted(cells.tolist()) == list(range(len(ij)))
    perm = unknown_ordering(ij, fields=3, extra=1, width=2)
    nc = len(ij)
    assert sorted(perm.tolist()) == list(range(3 * nc + 1)) and perm[-1] == 3 * nc
    assert perm[:3].tolist() == [cells[0], cells[0] + nc, cells[0] + 2 * nc]
    with pytest.raises(ValueError, match="width=0 must be >= 1"):
        nested_dissection(ij, width=0)


def test_the_ordering_reduces_the_fill_and_keeps_the_solution():
    """Paper n = 100 (full Jacobian, a state to 1e-4): SuperLU with the nested-dissection
    order against its own minimum-degree order (MMD_AT_PLUS_A) on the same matrix: 14 %
    less fill (n = 60: 5 %; n = 200: 18 %, 57.8 M against 70.7 M; the separators' share
    shrinks as the grid grows), the same solution to round-off."""
    K, model = flow_jacobian(fm.scene("paper", n=100, tolerance=1e-4))
    b = np.random.default_rng(1).standard_normal(K.shape[0])
    order = unknown_ordering(model.flow.cell_coordinates(), fields=3, extra=0,
                             width=model.flow.jacobian_reach[0])
    own, nested = DirectSolver(), DirectSolver(ordering=order)
    fill_own = (lambda lu: lu.lu.L.nnz + lu.lu.U.nnz)(own.factorize(K))
    fill_nested = (lambda lu: lu.lu.L.nnz + lu.lu.U.nnz)(nested.factorize(K))
    assert fill_nested < 0.9 * fill_own
    x, y = own.solve(b), nested.solve(b)
    assert np.linalg.norm(K @ y - b) <= 1e-10 * np.linalg.norm(b)
    assert np.abs(x - y).max() <= 1e-9 * np.abs(x).max()
