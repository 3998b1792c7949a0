"""Axisymmetric sections: the r-weighted mesh, the true gradient, the pipe's exact
solutions, the cone crusher's balances, the outputs, and the refusals."""

import numpy as np
import pytest
import fipy

import fipymodel as fm
from conftest import observed_order
from fipymodel.fv.operators import Affine, term_matrix

NS = [10, 20, 40]


def pipe_exact(scene, r):
    """Hagen-Poiseuille: vy = -S (R^2 - r^2) / (4 eta), S = g + p0 / H."""
    S = scene.g + scene.p0 / scene.H
    return -S * (scene.L ** 2 - r ** 2) / (4 * scene.eta0)


def test_the_half_section_is_fipys_cylindrical_grid():
    """The pipe's half section at n = 10 is the full rectangle [0, L] x [0, H]: its cells are
    FiPy's CylindricalGrid2D's, volumes r h^2 and face areas r_f h (zero on the axis), and
    FiPy's DiffusionTerm on it is the cylindrical grid's to round-off."""
    model = fm.Model(fm.scene("pipe", n=10))
    mesh, h = model.grid.mesh, model.grid.h
    ref = fipy.CylindricalGrid2D(nx=5, ny=10, dx=h, dy=h)
    x = np.asarray(mesh.cellCenters[0])
    np.testing.assert_allclose(np.asarray(mesh.cellVolumes), x * h * h, rtol=1e-14)
    np.testing.assert_allclose(np.asarray(mesh.cellVolumes), np.asarray(ref.cellVolumes),
                               rtol=1e-14)
    axis = np.asarray(model.grid.axis, dtype=bool)
    assert axis.sum() == 10 and np.all(model.disc.ops.areas[axis] == 0)
    mine, _ = term_matrix(fipy.DiffusionTerm(coeff=1.0), fipy.CellVariable(mesh=mesh))
    theirs, _ = term_matrix(fipy.DiffusionTerm(coeff=1.0), fipy.CellVariable(mesh=ref))
    assert abs(mine - theirs).max() <= 1e-14 * abs(theirs).max()
    assert not np.asarray(model.grid.walls, dtype=bool)[axis].any()      # the axis is no wall


def test_the_cell_gradient_is_the_gradient_not_the_divergence_form():
    """The Gauss sum of an r-weighted cell gives (1/r) d(r p)/dr: p = 1 would have the
    gradient 1/r.  The cell gradient subtracts p_P / r_P: exact for a constant, second
    order for p = r^2 away from the axis column."""
    model = fm.Model(fm.scene("pipe", n=20))
    ops = model.disc.ops
    r = np.asarray(model.grid.mesh.cellCenters[0])
    ones = Affine(ops.average + ops.first.multiply(~ops.interior[:, None]), np.zeros(ops.nf))
    gauss = ops.gauss_gradient(ones, 0)(np.ones(ops.nc))
    np.testing.assert_allclose(gauss, 1.0 / r, rtol=1e-12)
    assert np.abs(ops.cell_gradient(ones, 0)(np.ones(ops.nc))).max() < 1e-12
    assert np.abs(ops.cell_gradient(ones, 1)(np.ones(ops.nc))).max() < 1e-12


def test_hagen_poiseuille_is_second_order_with_its_flow_rate():
    """Measured: max |vy - exact| / max |exact| 1.01e-2, 2.51e-3, 6.25e-4 at n = 10, 20, 40;
    fm.outlet's outflow rate (the full turn, 2 pi r weights) against pi S R^4 / (8 eta):
    +4.0 %, +1.0 %, +0.25 % (second order: the wall cell's half-cell slope)."""
    errors, rates = [], []
    for n in NS:
        sc = fm.scene("pipe", n=n)
        ds = fm.solve(sc, progress=False)
        r = ds["x"].values
        exact = pipe_exact(sc, r)
        errors.append(np.nanmax(np.abs(ds["vy"].values - exact)) / np.abs(exact).max())
        S = sc.g + sc.p0 / sc.H
        rates.append(float(fm.outlet(ds)["outflow_rate"]) / (np.pi * S * sc.L ** 4
                                                             / (8 * sc.eta0)) - 1)
        assert np.nanmax(np.abs(ds["vx"].values)) < 1e-12
    assert observed_order(NS, errors) >= 1.95 and errors[-1] < 7e-4
    assert observed_order(NS, np.abs(rates)) >= 1.95 and abs(rates[-1]) < 3e-3


def test_the_heated_pipe_is_second_order():
    """T = Pe Ec S^2 (R^4 - r^4) / (64 eta) (beta = 0): max relative errors 8.9e-2, 2.1e-2,
    5.1e-3 at n = 10, 20, 40 (orders 2.09, 2.04)."""
    errors = []
    for n in NS:
        sc = fm.scene("pipe-thermal", n=n)
        ds = fm.solve(sc, progress=False)
        r = ds["x"].values
        S = sc.g + sc.p0 / sc.H
        exact = sc.Pe * sc.Ec * S ** 2 * (sc.L ** 4 - r ** 4) / (64 * sc.eta0)
        errors.append(np.nanmax(np.abs(ds["T"].values - exact)) / exact.max())
    assert observed_order(NS, errors) >= 1.9 and errors[-1] < 6e-3


@pytest.fixture(scope="module")
def cone():
    model = fm.Model(fm.scene("cone-crusher", n=20))
    state, report = fm.solve_steady(model)
    assert report.converged
    return model, state, fm.solve(fm.scene("cone-crusher", n=20), progress=False)


def test_the_cone_balances_its_mass_and_nothing_crosses_the_axis(cone):
    model, state, ds = cone
    axis = np.asarray(model.grid.axis, dtype=bool)
    assert axis.sum() > 0 and np.all(state.flux[axis] == 0.0)
    # the solver's tolerance, 1e-8 of the continuity rows
    assert float(fm.balance(ds)["mass_balance_error"]) < 1e-8
    inflow, outflow = model.disc.boundary_flow_rates(state.flux)
    assert float(fm.outlet(ds)["outflow_rate"]) == pytest.approx(2 * np.pi * outflow, rel=1e-12)
    # v_r vanishes on the axis as r (smooth, odd in r): the second column's v_r is three
    # times the first's (r = 3h/2 against h/2); measured 2.79 ... 2.96 at n = 20 and
    # 2.94 ... 2.99 at n = 40, rows where v_r is not negligible
    vx = ds["vx"].values
    rows = np.abs(vx[:, 0]) > 1e-3 * np.nanmax(np.abs(vx))
    ratio = vx[rows, 1] / vx[rows, 0]
    assert rows.sum() > 10 and np.all((ratio > 2.7) & (ratio < 3.05))


def test_the_cone_result_names_its_geometry(cone, tmp_path):
    _, _, ds = cone
    assert ds.attrs["geometry"] == "axisymmetric" and ds["x"].attrs["long_name"] == "radius"
    out = fm.outlet(ds)
    assert float(out["width"]) == pytest.approx(2 * 0.2) and float(out["centre"]) == 0.0
    assert float(fm.wall(ds)["force_x"]) == 0.0           # the radial parts cancel over a turn
    assert float(fm.wall(ds)["force_y"]) < 0               # the medium pushes the cone down
    again = fm.solve(fm.scene_from_attrs(ds.attrs), progress=False)
    np.testing.assert_array_equal(again["vy"].values, ds["vy"].values)


def test_simplec_reaches_the_coupled_answer_on_the_pipe():
    coupled = fm.solve(fm.scene("pipe", n=10), progress=False)
    simplec = fm.solve(fm.scene("pipe", n=10, solver="simplec"), progress=False)
    assert simplec.attrs["converged"] == 1
    scale = np.nanmax(np.abs(coupled["vy"].values))
    assert np.nanmax(np.abs(simplec["vy"].values - coupled["vy"].values)) < 1e-6 * scale


@pytest.mark.parametrize("changes, words", [
    ({"domain": "cavity", "grinding": "none"}, "no axisymmetric form"),
    ({"geometry": "round"}, "geometry='round'"),
])
def test_what_the_axisymmetric_section_cannot_do_is_refused_by_name(changes, words):
    with pytest.raises((fm.ParameterError, ValueError), match=words):
        fm.scene("cone-crusher", **changes)


def test_a_polygon_of_the_half_section_is_the_funnel(cone):
    """Shapes describe the half section x >= 0: the funnel's right half as a polygon (its
    edge on the axis included) gives the cone crusher's mask and answer."""
    _, _, ds = cone
    half = [[0, 0], [0.2, 0], [0.5, 0.3], [0.5, 1.0], [0, 1.0]]
    mine = fm.solve(fm.scene("cone-crusher", n=20, shape=half), progress=False)
    np.testing.assert_array_equal(mine["mask"].values, ds["mask"].values)
    np.testing.assert_allclose(mine["vy"].values, ds["vy"].values, rtol=0, atol=1e-12)


def test_the_cone_start_up_runs_and_exports_its_half_section(tmp_path):
    """cone-crusher-startup from empty to t = 0.1: converged snapshots, the outflow rising;
    its VTK series holds the half section (x >= 0) and says it is axisymmetric."""
    import meshio
    ds = fm.solve(fm.scene("cone-crusher-startup", n=20, t_end=0.1, snapshots=(0.05, 0.1)),
                  progress=False)
    assert ds.attrs["converged"] == 1 and ds.sizes["time"] == 2
    rates = [float(fm.outlet(ds.isel(time=k))["outflow_rate"]) for k in (0, 1)]
    assert 0 < rates[0] < rates[1]
    fm.to_vtk(ds, tmp_path / "cone.vtu")
    mesh = meshio.read(sorted(tmp_path.glob("cone*.vtu"))[-1])
    assert abs(mesh.points[:, 0].min()) < 1e-12 and mesh.points[:, 0].max() == pytest.approx(0.5)
    assert "axisymmetric" in (tmp_path / sorted(p.name for p in tmp_path.glob("cone*.vtu"))[-1]
                              ).read_text()
