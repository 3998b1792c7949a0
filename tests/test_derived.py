"""fm.outlet, fm.wall, fm.balance: the numbers researchers report, from a result (or its file).

The checks are exact solutions (the channel's wall shear), conservation (the
discrete momentum balance closes over the boundary with the stored
tractions), and agreement with numbers computed independently by the solver
side (the energy balance's outlet mean T and dissipated power).
"""

import numpy as np
import pytest
import xarray as xr

import fipymodel as fm
from fipymodel.balances.traction import traction


@pytest.fixture(scope="module")
def channel_push():
    """Poiseuille channel pushed by p0 = 1: S = g + p0 / H."""
    # solved to 1e-12, so the discrete shear is exact to rounding (to the default 1e-8
    # it is within 8.5e-10 of it)
    return fm.solve(fm.scene("channel", n=10, p0=1.0, tolerance=1e-12))


@pytest.fixture(scope="module")
def paper():
    return fm.solve(fm.scene("paper", n=20))


def test_channel_wall_shear_is_the_exact_s_l(channel_push):
    ds = channel_push
    S = ds.attrs["g"] + ds.attrs["p0"] / ds.attrs["H"]
    w = fm.wall(ds)
    vertical = np.abs(ds["wall_normal_x"].values) > 0.5
    assert vertical.all()                          # a channel's walls are x = +-L
    # each row carries S 2L h between its two walls (conservation, fully developed):
    # the discrete shear is exact to rounding
    np.testing.assert_allclose(w["shear_stress"].values, S * ds.attrs["L"], rtol=1e-10)
    # the normal part: the medium presses on each wall with the exact pressure p0 y / H
    # (the viscous normal stress of a fully developed flow is 0), outwards: t_x = p n_x
    nx = ds["wall_normal_x"].values
    np.testing.assert_allclose(w["traction_x"].values,
                               nx * ds.attrs["p0"] * w["wall_y"].values / ds.attrs["H"],
                               rtol=0, atol=1e-12)
    # the force of the medium on the walls: its weight and the inlet push, downwards
    assert float(w["force_y"]) == pytest.approx(-S * 2 * ds.attrs["L"] * ds.attrs["H"], rel=1e-10)
    assert abs(float(w["force_x"])) < 1e-12
    # the stored headline number against the exact force, not against fm.wall (which
    # computes it: that comparison would hold by construction)
    assert ds.attrs["wall_force_y"] == pytest.approx(-S * 2 * ds.attrs["L"] * ds.attrs["H"],
                                                     rel=1e-10)


def _momentum_imbalance(model, state, parts=("pressure", "viscous", "spin")):
    """Sum over the boundary of t A + gravity - momentum outflow, per component,
    over the weight g V (zero at the steady discrete answer)."""
    disc, ops = model.disc, model.disc.ops
    t = traction(model.flow, state)
    total = sum({"pressure": -t.pressure * t.normals, "viscous": t.viscous,
                 "spin": t.spin}[p] for p in parts)
    on, V = ~ops.interior, ops.volumes.sum()
    out = []
    for k, name in enumerate(("vx", "vy")):
        flux = (state.flux * disc.v_face[k](state[name]))[on].sum() if disc.inertia else 0.0
        out.append((np.sum((total[k] * ops.areas)[on]) - (disc.g * V if k else 0.0) - flux)
                   / (disc.g * V))
    return np.array(out)


@pytest.mark.parametrize("name", ["paper", "paper-micropolar", "funnel-newtonian"])
def test_tractions_close_the_discrete_momentum_balance(name):
    """Solved to residuals 1e-11, the momentum balance closes to ~1e-12 of the
    weight (measured: paper 4.9e-13, paper-micropolar 2.0e-12, funnel-newtonian
    5.5e-16): the stored tractions are the solver's own boundary terms.
    Leaving a part out breaks it (viscous part: 0.35 .. 0.46; spin part of
    paper-micropolar: 0.043)."""
    model = fm.Model(fm.scene(name, n=20, tolerance=1e-11))
    state, report = fm.solve_steady(model)
    assert report.converged
    assert np.max(np.abs(_momentum_imbalance(model, state))) < 1e-9
    assert np.max(np.abs(_momentum_imbalance(model, state, ("pressure", "spin")))) > 0.1
    if name == "paper-micropolar":
        assert np.max(np.abs(_momentum_imbalance(model, state, ("pressure", "viscous")))) > 1e-2


def test_outlet_flux_weighted_means(paper):
    """The outlet mean J, fm.outlet's and the stored attribute (which fm.outlet
    computes), against the flux-weighted mean computed here: each outlet face's
    flux times the J of the cell above it, found by the face's x (not by order).
    The flux weighting matters: the plain mean of the bottom row differs (checked)."""
    ds = paper
    out = fm.outlet(ds)
    F = ds["outlet_flux"].values
    J = ds["J"].isel(y=0).sel(x=ds["outlet_x"].values, method="nearest").values
    assert np.allclose(ds["x"].sel(x=ds["outlet_x"].values, method="nearest").values,
                       ds["outlet_x"].values, atol=1e-12)   # the cell right above each face
    assert np.all(np.isfinite(J)) and J.size == ds["mask"].isel(y=0).values.sum()
    mine = np.sum(F * J) / np.sum(F)
    assert float(out["mean_J"]) == pytest.approx(mine, rel=1e-12)
    assert ds.attrs["outlet_mean_J"] == pytest.approx(mine, rel=1e-12)
    assert abs(mine - np.mean(J)) > 1e-3 * mine            # weighting is not a no-op here
    # a consistency check, not an independent one: both sum the same face fluxes
    assert float(out["outflow_rate"]) == pytest.approx(ds.attrs["outflow_rate"], rel=1e-12)
    assert 1.0 < float(out["mean_J"]) < ds.attrs["J0"]
    # the represented outlet is 2 L0 wide on this grid, centred on the axis
    assert float(out["width"]) == pytest.approx(ds.attrs["outlet_width_represented"])
    assert abs(float(out["centre"])) < 1e-12
    assert out["mean_J"].attrs["long_name"] and out["mean_J"].attrs["units"] == "1"


def test_balance_and_thermal_numbers_agree_with_the_solver_side():
    """fm.outlet's mean T and fm.balance's dissipated power (from the file's
    fields) against the energy balance's own diagnostics (from the model): a
    consistency check of two code paths; then both against the exact channel
    answers: fully developed T = Pe Ec S^2 (L^4 - x^4) / (12 eta), vy ~ L^2 - x^2,
    so the flux-weighted outlet mean is 32/35 of the centre value, and
    int Phi dV = 2 S^2 L^3 H / (3 eta).  Measured at n = 10: mean T 2.4 % high
    (0.60 % at n = 20: order 2); tolerance 5e-2 (margin 2)."""
    ds = fm.solve(fm.scene("channel-thermal", n=10))
    b, out = fm.balance(ds), fm.outlet(ds)
    assert float(b["mass_balance_error"]) < 1e-10
    assert float(b["dissipated_power"]) == pytest.approx(ds.attrs["dissipated_power"], rel=1e-12)
    assert float(out["mean_T"]) == pytest.approx(ds.attrs["outlet_mean_T"], rel=1e-12)
    a, S = ds.attrs, ds.attrs["g"] + ds.attrs["p0"] / ds.attrs["H"]
    T_centre = a["Pe"] * a["Ec"] * S ** 2 * a["L"] ** 4 / (12 * a["eta0"])
    assert float(out["mean_T"]) == pytest.approx(32 / 35 * T_centre, rel=5e-2)
    assert float(b["dissipated_power"]) == pytest.approx(
        2 * S ** 2 * a["L"] ** 3 * a["H"] / (3 * a["eta0"]), rel=5e-2)


def test_derived_quantities_from_a_file_and_along_time_and_sweep(paper, tmp_path):
    path = tmp_path / "paper.nc"
    paper.to_netcdf(path)
    with fm.open_result(path) as back:
        for f in (fm.outlet, fm.wall, fm.balance):
            xr.testing.assert_allclose(f(back), f(paper))
    study = fm.sweep(fm.scene("channel", n=10), p0=[0.0, 1.0], progress=False)
    force = fm.wall(study)["force_y"]
    assert force.dims == ("p0",)
    np.testing.assert_allclose(force.values, -(study.attrs["g"] + np.array([0.0, 1.0])), rtol=1e-9)
    assert study["wall_force_y"].attrs["long_name"].startswith("y-force")
    assert study["outflow_rate"].attrs["units"] == "1"
    assert study["p0"].attrs["long_name"] and study["p0"].attrs["units"] == "1"


def test_an_old_file_is_read_and_named_and_a_newer_one_refused(paper, tmp_path):
    old = paper.drop_vars([v for v in paper.variables
                           if set(paper[v].dims) & set(fm.output.derived.FACE_DIMS)])
    del old.attrs["format_version"]
    old.to_netcdf(tmp_path / "old.nc")
    with fm.open_result(tmp_path / "old.nc") as back:
        with pytest.raises(KeyError, match="format_version 1.*re-run the scene"):
            fm.outlet(back)
    newer = paper.copy()
    newer.attrs["format_version"] = fm.output.provenance.FORMAT_VERSION + 1
    newer.to_netcdf(tmp_path / "new.nc")
    newest = fm.output.provenance.FORMAT_VERSION
    with pytest.raises(fm.ParameterError, match=f"format_version {newest + 1}.*newer fipymodel"):
        fm.open_result(tmp_path / "new.nc")
    xr.Dataset({"a": ("x", [1.0])}).to_netcdf(tmp_path / "other.nc")
    with pytest.raises(fm.ParameterError, match="not a fipymodel result"):
        fm.open_result(tmp_path / "other.nc")


def test_a_study_whose_cases_carry_different_fields_keeps_them_all():
    """kappa swept through 0: omega exists only where kappa > 0; fm.outlet
    averages it (NaN in the case without spin; zero by antisymmetry with it)."""
    study = fm.sweep(fm.scene("channel-micropolar", n=10), kappa=[0.0, 1.0], progress=False)
    assert set(study.attrs["transported"].split(", ")) == {"omega"}
    out = fm.outlet(study)
    assert np.isnan(float(out["mean_omega"].sel(kappa=0.0)))
    assert abs(float(out["mean_omega"].sel(kappa=1.0))) < 1e-12    # omega is odd in x
