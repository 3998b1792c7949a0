"""The statement criteria themselves: they read the grid right and can fail."""

import numpy as np
import pytest

import fipymodel as fm
from fipymodel import statements as st


@pytest.fixture(scope="module")
def paper():
    model = fm.Model(fm.scene("paper", n=30))
    state, info = fm.solve_steady(model)
    return model, fm.state_dataset(model, state, info)


def test_wall_cells_are_the_cells_of_the_mesh_wall_faces(paper):
    model, ds = paper
    from_mesh = np.zeros(model.grid.mask.size, dtype=bool)
    cells = model.grid.cell_index[np.unique(model.disc.ops.id0[np.asarray(model.grid.walls)])]
    from_mesh[cells] = True
    np.testing.assert_array_equal(st.wall_cells(ds), from_mesh.reshape(model.grid.mask.shape))


def test_outlet_values_are_the_cells_on_outlet_faces(paper):
    model, ds = paper
    outlet = model.disc.ops.id0[np.asarray(model.grid.outlet)]
    J = model.grid.to_full(ds["J"].values[model.grid.mask])   # round trip through the mask
    assert sorted(st.outlet_values(ds, "J")) == pytest.approx(
        sorted(ds["J"].values[model.grid.mask][outlet]))
    assert np.isfinite(J).sum() == model.grid.number_of_cells


def test_symmetry_criterion_detects_a_perturbation(paper):
    _, ds = paper
    assert st.statement_1(ds).holds
    bad = ds.copy(deep=True)
    bad["p"].values[10, 3] *= 1 + 1e-6
    verdict = st.statement_1(bad)
    assert not verdict.holds and verdict.failed_checks() == ["p symmetric"]


def test_lam_criterion_reads_the_order_of_the_outlet_means(paper):
    _, ds = paper
    base = ds.expand_dims(lam=[0.05, 0.2]).copy(deep=True)
    J = base["J"].values
    J[1] = np.where(np.isfinite(J[1]), 1.1, np.nan)      # lam = 0.2: J = 1.1 everywhere
    verdict = st.statement_7(base)
    assert verdict.holds and verdict.measured["outlet_fraction_J_below_1.25_lam0.2"] == 1.0
    J[1] = np.where(np.isfinite(J[1]), 30.0, np.nan)
    assert not st.statement_7(base).holds
