"""Parametric sweeps: swept parameters become dimensions; failures are contained."""

import numpy as np
import pytest
import xarray as xr

import fipymodel as fm


@pytest.fixture(scope="module")
def study():
    return fm.sweep(fm.scene("paper", n=20), lam=[0.05, 0.2], alpha=[1.0, 1.575], workers=1,
                    progress=False)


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
                  max_iterations=[2, 5000], workers=1, progress=False)
    failed, ok = ds.sel(max_iterations=2), ds.sel(max_iterations=5000)
    assert np.all(np.isnan(failed["vy"].values)) and "max-iterations" in str(failed["error"].values)
    assert ok["converged"] == 1 and str(ok["error"].values) == ""
    assert ds.attrs["failed_cases"] == 1


def test_grid_parameters_cannot_be_swept():
    with pytest.raises(ValueError, match="cannot sweep 'n'"):
        fm.sweep(fm.scene("channel"), n=[10, 20], workers=1)


def test_study_from_the_cli(tmp_path, capsys):
    from fipymodel.cli import main
    spec = tmp_path / "lam.toml"
    spec.write_text('[scene]\nbase = "paper"\nn = 20\n\n[sweep]\nlam = [0.05, 0.2]\n')
    out = tmp_path / "lam.nc"
    assert main(["study", str(spec), "--out", str(out), "--quiet", "--workers", "1"]) == 0
    ds = xr.load_dataset(out)
    assert list(ds["lam"].values) == [0.05, 0.2] and ds["J"].dims[0] == "lam"
    bad = tmp_path / "bad.toml"
    bad.write_text('[sweep]\netaa = [1, 2]\n')
    assert main(["study", str(bad), "--quiet"]) == 2
    assert "unknown parameter 'etaa'" in capsys.readouterr().err


def _computed(ds):
    """The study's results without the timings and execution details."""
    from fipymodel.study import EXECUTION_ATTRS
    out = ds.drop_vars([v for v in ds.data_vars if v.startswith(("wall_time", "time_"))])
    out.attrs = {k: v for k, v in ds.attrs.items() if k not in EXECUTION_ATTRS}
    return out


TINY = dict(lam=[0.05, 0.2], alpha=[1.0, 1.575])


def test_serial_two_workers_and_dask_give_identical_datasets(tmp_path):
    distributed = pytest.importorskip("distributed")
    base = fm.scene("paper", n=12)
    serial = fm.sweep(base, workers=1, progress=False, **TINY)
    pool = fm.sweep(base, workers=2, progress=False, **TINY)
    assert pool.attrs["workers"] == 2 and pool.attrs["cases_run"] == 4
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        dask = fm.sweep(base, scheduler=cluster.scheduler_address, progress=False, **TINY)
    assert dask.attrs["scheduler"].startswith("tcp://")
    xr.testing.assert_identical(_computed(serial), _computed(pool))
    xr.testing.assert_identical(_computed(serial), _computed(dask))


def test_zipped_lists_share_one_dimension():
    ds = fm.sweep(fm.scene("paper", n=12), zipped={"eta0": [0.01, 0.02], "eta_star": [0.1, 0.3]},
                  lam=[0.05, 0.2], workers=1, progress=False)
    assert ds["J"].dims == ("lam", "zip", "y", "x") and ds.attrs["cases"] == 4
    assert list(ds["eta_star"].values) == [0.1, 0.3] and ds["eta_star"].dims == ("zip",)
    single = fm.solve(fm.scene("paper", n=12, eta0=0.02, eta_star=0.3, lam=0.05))
    assert np.allclose(ds["p"].isel(zip=1).sel(lam=0.05).values, single["p"].values,
                       equal_nan=True, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="same length"):
        fm.sweep(fm.scene("paper", n=12), zipped={"eta0": [0.01], "eta_star": [0.1, 0.3]})


def test_rerun_reuses_finished_cases(tmp_path):
    """A store keeps each case; a second run with one more value solves only that one."""
    store = tmp_path / "cases"
    first = fm.sweep(fm.scene("paper", n=12), lam=[0.05, 0.2], workers=1, store=store,
                     progress=False)
    assert first.attrs["cases_run"] == 2 and len(list(store.glob("*.nc"))) == 2
    again = fm.sweep(fm.scene("paper", n=12), lam=[0.05, 0.125, 0.2], workers=1, store=store,
                     progress=False)
    assert again.attrs["cases_run"] == 1 and again.attrs["cases_reused"] == 2
    subset = _computed(again.sel(lam=[0.05, 0.2]))
    subset.attrs["cases"] = 2
    xr.testing.assert_identical(subset, _computed(first))


def test_killed_study_resumes_and_reruns_only_the_unfinished_cases(tmp_path):
    import signal
    import subprocess
    import sys
    import time
    spec = tmp_path / "s.toml"
    spec.write_text('[scene]\nbase = "paper"\nn = 20\n\n[sweep]\n'
                    'lam = [0.05, 0.1, 0.15, 0.2]\nalpha = [1.0, 1.575]\n')
    out, store = tmp_path / "s.nc", tmp_path / "s.nc.cases"
    cmd = [sys.executable, "-m", "fipymodel.cli", "study", str(spec), "--out", str(out),
           "--workers", "1", "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 120
    while time.time() < deadline and len(list(store.glob("*.nc"))) < 2:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = len(list(store.glob("*.nc")))
    assert 2 <= done < 8 and not out.exists(), "the kill should land mid-study"
    rerun = subprocess.run(cmd, capture_output=True, text=True, check=True)
    assert f"{done} reused" in rerun.stdout, rerun.stdout
    resumed = xr.load_dataset(out)
    assert resumed.attrs["cases_run"] == 8 - done and resumed.attrs["cases_reused"] == done
    fresh = fm.sweep(fm.scene("paper", n=20), lam=[0.05, 0.1, 0.15, 0.2], alpha=[1.0, 1.575],
                     workers=1, progress=False)
    for var in ("vx", "vy", "p", "J", "iterations", "converged"):
        np.testing.assert_array_equal(resumed[var].values, fresh[var].values)


def test_failed_case_in_a_worker_is_kept_and_not_rerun(tmp_path):
    base = fm.scene("funnel-newtonian", n=12, inertia=True, eta0=0.1, solver="simplec")
    store = tmp_path / "cases"
    ds = fm.sweep(base, max_iterations=[2, 5000], workers=2, store=store, progress=False)
    assert ds.attrs["failed_cases"] == 1 and "max-iterations" in str(ds["error"].sel(max_iterations=2).values)
    assert ds["converged"].sel(max_iterations=5000) == 1
    assert len(list(store.glob("*.failed"))) == 1
    again = fm.sweep(base, max_iterations=[2, 5000], workers=2, store=store, progress=False)
    assert again.attrs["cases_run"] == 0 and again.attrs["failed_cases"] == 1


def test_zip_table_in_a_study_file(tmp_path):
    from fipymodel.cli import main
    spec = tmp_path / "pairs.toml"
    spec.write_text('[scene]\nbase = "paper"\nn = 12\n\n[zip]\ndim = "pair"\n'
                    'eta0 = [0.01, 0.02]\neta_star = [0.1, 0.3]\n')
    out = tmp_path / "pairs.nc"
    assert main(["study", str(spec), "--out", str(out), "--quiet", "--workers", "1"]) == 0
    ds = xr.load_dataset(out)
    assert ds["J"].dims == ("pair", "y", "x") and list(ds["eta0"].values) == [0.01, 0.02]
    assert (tmp_path / "pairs.nc.cases").is_dir()
