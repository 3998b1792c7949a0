"""Parametric sweeps: swept parameters become dimensions; failures are contained."""

import numpy as np
import pytest
import xarray as xr

import fipymodel as fm


@pytest.fixture(scope="module")
def study():
    return fm.sweep(fm.scene("paper", n=20), lam=[0.05, 0.2], alpha=[1.0, 1.575], progress=False)


def test_dimensions_and_statistics(study):
    assert study["J"].dims == ("lam", "alpha", "y", "x")
    assert study["iterations"].dims == ("lam", "alpha")
    assert np.all(study["converged"].values == 1) and study.attrs["failed_cases"] == 0
    assert "lam" not in study.attrs and study.attrs["eta0"] == 0.01


def test_each_slice_equals_the_single_run(study):
    single = fm.solve(fm.scene("paper", n=20, lam=0.2, alpha=1.0))
    sl = study.sel(lam=0.2, alpha=1.0)
    assert np.allclose(sl["J"].values, single["J"].values, equal_nan=True, rtol=0, atol=1e-12)
    # more grinding (alpha) lowers J; larger lam raises it (see test_paper_statements)
    outlet = lambda ds: np.nanmean(ds["J"].isel(y=0).values)
    assert outlet(study.sel(lam=0.2, alpha=1.575)) < outlet(study.sel(lam=0.2, alpha=1.0))


def test_netcdf_round_trip(study, tmp_path):
    path = tmp_path / "study.nc"
    study.to_netcdf(path)
    back = xr.load_dataset(path)
    assert np.allclose(back["J"].values, study["J"].values, equal_nan=True)


def test_failed_case_is_nan_with_its_message():
    ds = fm.sweep(fm.scene("funnel-newtonian", n=20, inertia=True, eta0=0.1, solver="simplec"),
                  max_iterations=[2, 5000], progress=False)
    failed, ok = ds.sel(max_iterations=2), ds.sel(max_iterations=5000)
    assert np.all(np.isnan(failed["vy"].values)) and "max-iterations" in str(failed["error"].values)
    assert ok["converged"] == 1 and str(ok["error"].values) == ""
    assert ds.attrs["failed_cases"] == 1


def test_grid_parameters_cannot_be_swept():
    with pytest.raises(ValueError, match="cannot sweep 'n'"):
        fm.sweep(fm.scene("channel"), n=[10, 20])


def test_study_from_the_cli(tmp_path, capsys):
    from fipymodel.cli import main
    spec = tmp_path / "lam.toml"
    spec.write_text('[scene]\nbase = "paper"\nn = 20\n\n[sweep]\nlam = [0.05, 0.2]\n')
    out = tmp_path / "lam.nc"
    assert main(["study", str(spec), "--out", str(out), "--quiet"]) == 0
    ds = xr.load_dataset(out)
    assert list(ds["lam"].values) == [0.05, 0.2] and ds["J"].dims[0] == "lam"
    bad = tmp_path / "bad.toml"
    bad.write_text('[sweep]\netaa = [1, 2]\n')
    assert main(["study", str(bad), "--quiet"]) == 2
    assert "unknown parameter 'etaa'" in capsys.readouterr().err
