"""Parametric sweeps: swept parameters become dimensions; failures are contained and counted."""

import logging
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import xarray as xr

import fipymodel as fm
from fipymodel.cli import main
from fipymodel.sweeps.sweep import EXECUTION_ATTRS

N = 10          # the coarsest funnel grid the grid check accepts (h divides L - L0)
#: a straight channel with J: solved in a few hundredths of a second (tests of the machinery)
CHANNEL = fm.scene("channel", n=8, grinding="compression-only")
AXES = dict(lam=[0.05, 0.2], alpha=[1.0, 1.575])


@pytest.fixture(scope="module")
def study():
    return fm.sweep(fm.scene("paper", n=N), workers=1, progress=False, **AXES)


def _computed(ds):
    """The study's results without the timings and execution details."""
    out = ds.drop_vars([v for v in ds.data_vars if v.startswith(("wall_time", "time_"))])
    out.attrs = {k: v for k, v in ds.attrs.items() if k not in EXECUTION_ATTRS}
    return out


def test_dimensions_and_statistics(study):
    assert study["J"].dims == ("lam", "alpha", "y", "x")
    assert study["iterations"].dims == ("lam", "alpha")
    assert np.all(study["converged"].values == 1) and study.attrs["failed_cases"] == 0
    assert "lam" not in study.attrs and study.attrs["eta0"] == 0.01


def test_each_slice_equals_the_single_run(study):
    single = fm.solve(fm.scene("paper", n=N, lam=0.2, alpha=1.0))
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
    ds = fm.sweep(fm.scene("paper", n=N), max_iterations=[2, 200], workers=1, progress=False)
    failed, ok = ds.sel(max_iterations=2), ds.sel(max_iterations=200)
    assert np.all(np.isnan(failed["vy"].values)) and "max-iterations" in str(failed["error"].values)
    assert ok["converged"] == 1 and str(ok["error"].values) == ""
    assert ds.attrs["failed_cases"] == 1


def test_all_cases_failed_still_gives_a_dataset():
    ds = fm.sweep(fm.scene("paper", n=N), max_iterations=[1, 2], workers=1, progress=False)
    assert ds.attrs["failed_cases"] == 2 and ds["error"].dims == ("max_iterations",)
    assert all("max-iterations" in m for m in ds["error"].values)


def test_variables_of_some_cases_only_are_kept_in_either_order():
    """grinding='none' has no J: J is NaN for it and present for the other case, and both
    orders of the axis give the same Dataset."""
    order = ["none", "compression-only"]
    ds = fm.sweep(CHANNEL, grinding=order, workers=1, progress=False)
    assert ds["J"].dims == ("grinding", "y", "x")
    assert bool(ds["J"].sel(grinding="none").isnull().all())
    single = fm.solve(CHANNEL)
    np.testing.assert_array_equal(ds["J"].sel(grinding="compression-only").values,
                                  single["J"].values)
    # attributes of J cases only become variables, NaN where absent
    assert np.isnan(ds["max_J"].sel(grinding="none")) and ds["max_J"].sel(
        grinding="compression-only") == single.attrs["max_J"]
    assert np.isnan(ds["fraction_J_outside"].sel(grinding="none"))
    other = fm.sweep(CHANNEL, grinding=order[::-1], workers=1, progress=False)
    xr.testing.assert_identical(_computed(ds), _computed(other.sel(grinding=order)))


@pytest.mark.parametrize("axis, values, match", [
    ("n", [10, 20], "cannot sweep 'n'"),
    ("snapshots", [[0.1], [0.2]], "cannot sweep 'snapshots'"),
    ("domain", ["crusher", "cavity"], "cannot sweep 'domain'"),
    ("name", ["a", "b"], "unknown parameter 'name' .not sweepable"),
    ("lam", "0.1", "must be a list"),
])
def test_what_cannot_be_swept_is_refused(axis, values, match):
    with pytest.raises(fm.ParameterError, match=match):
        fm.sweep(fm.scene("paper", n=N), workers=1, **{axis: values})


def test_t_end_of_a_transient_scene_cannot_be_swept():
    with pytest.raises(fm.ParameterError, match="cannot sweep 't_end'"):
        fm.sweep(fm.scene("paper-startup", n=N), t_end=[1.0, 2.0], workers=1)


def test_repeated_values_warn_and_are_solved_once(caplog):
    with caplog.at_level(logging.WARNING, logger="fipymodel"):
        ds = fm.sweep(fm.scene("channel", n=8), eta0=[1.0, 2.0, 1.0], workers=1, progress=False)
    assert "repeated values [1.0]" in caplog.text
    assert ds.attrs["cases_run"] == 2 and ds.attrs["cases_reused"] == 1
    np.testing.assert_array_equal(ds["vy"].isel(eta0=0).values, ds["vy"].isel(eta0=2).values)


def test_study_from_the_cli(tmp_path, capsys):
    spec = tmp_path / "lam.toml"
    spec.write_text('[scene]\nbase = "channel"\nn = 8\ngrinding = "compression-only"\n\n'
                    '[sweep]\nlam = [0.05, 0.2]\n')
    out = tmp_path / "lam.nc"
    assert main(["study", str(spec), "--out", str(out), "--quiet", "--workers", "1"]) == 0
    ds = xr.load_dataset(out)
    assert list(ds["lam"].values) == [0.05, 0.2] and ds["J"].dims[0] == "lam"
    bad = tmp_path / "bad.toml"
    bad.write_text('[sweep]\netaa = [1, 2]\n')
    assert main(["study", str(bad), "--quiet"]) == 2
    assert "unknown parameter 'etaa'" in capsys.readouterr().err


def test_study_with_a_failed_case_writes_its_file_and_exits_3(tmp_path, capsys):
    spec = tmp_path / "it.toml"
    spec.write_text(f'[scene]\nbase = "paper"\nn = {N}\n\n[sweep]\nmax_iterations = [2, 200]\n')
    out = tmp_path / "it.nc"
    assert main(["study", str(spec), "--out", str(out), "--quiet", "--workers", "1"]) == 3
    captured = capsys.readouterr()
    assert "2 cases (1 failed" in captured.out and "written" in captured.out
    assert "failed: max_iterations=2: max-iterations" in captured.err
    assert "1 of 2 cases failed" in captured.err
    ds = xr.load_dataset(out)
    assert ds.attrs["failed_cases"] == 1 and ds["converged"].sel(max_iterations=200) == 1


def test_run_that_does_not_converge_writes_nothing_and_exits_3(tmp_path, capsys):
    out = tmp_path / "r.nc"
    assert main(["run", "paper", "--n", str(N), "--set", "max_iterations=2", "--quiet",
                 "--out", str(out)]) == 3
    assert "max-iterations" in capsys.readouterr().err and not out.exists()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("table, message", [
    ('sweep = [1, 2]\n', "must be a [sweep] table"),
    ('[sweep]\nsnapshots = [[0.1], [0.2]]\n', "cannot sweep 'snapshots'"),
    ('[sweep]\nlam = [0.1]\n[zip]\ndim = 3\neta0 = [0.01]\n', "dim = 3 must be a name"),
])
def test_bad_study_files_exit_2_with_a_reason(tmp_path, capsys, table, message):
    spec = tmp_path / "bad.toml"
    spec.write_text(table)
    assert main(["study", str(spec), "--out", str(tmp_path / "o.nc"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_zipped_lists_share_one_dimension():
    ds = fm.sweep(CHANNEL, zipped={"eta0": [1.0, 2.0], "g": [0.5, 0.9]}, p0=[0.0, 1.0],
                  workers=1, progress=False)
    assert ds["J"].dims == ("p0", "zip", "y", "x") and ds.attrs["cases"] == 4
    assert list(ds["g"].values) == [0.5, 0.9] and ds["g"].dims == ("zip",)
    single = CHANNEL.replace(eta0=2.0, g=0.9, p0=1.0)
    assert np.allclose(ds["p"].isel(zip=1).sel(p0=1.0).values, fm.solve(single)["p"].values,
                       equal_nan=True, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="same length"):
        fm.sweep(CHANNEL, zipped={"eta0": [1.0], "g": [0.5, 0.9]})


def test_rerun_reuses_finished_cases(tmp_path):
    """A store keeps each case; a second run with one more value solves only that one."""
    store = tmp_path / "cases"
    first = fm.sweep(CHANNEL, lam=[0.05, 0.2], workers=1, store=store, progress=False)
    assert first.attrs["cases_run"] == 2 and len(list(store.glob("*.nc"))) == 2
    assert not list(store.glob("*.lock")) and not list(store.glob(".*"))
    again = fm.sweep(CHANNEL, lam=[0.05, 0.125, 0.2], workers=1, store=store, progress=False)
    assert again.attrs["cases_run"] == 1 and again.attrs["cases_reused"] == 2
    subset = _computed(again.sel(lam=[0.05, 0.2]))
    subset.attrs["cases"] = 2
    xr.testing.assert_identical(subset, _computed(first))


def test_killed_study_resumes_and_reruns_only_the_unfinished_cases(study, tmp_path, capsys,
                                                                  caplog):
    spec = tmp_path / "s.toml"
    spec.write_text(f'[scene]\nbase = "paper"\nn = {N}\n\n[sweep]\n'
                    f'lam = {AXES["lam"]}\nalpha = {AXES["alpha"]}\n')
    out, store = tmp_path / "s.nc", tmp_path / "s.nc.cases"
    args = ["study", str(spec), "--out", str(out), "--workers", "1", "--quiet"]
    proc = subprocess.Popen([sys.executable, "-m", "fipymodel.cli", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 120
    while time.time() < deadline and not list(store.glob("*.nc")):
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = len(list(store.glob("*.nc")))
    assert 1 <= done < 4 and not out.exists(), "the kill should land mid-study"
    # the lock of the case being solved (0 between two cases); a kill that lands
    # between a case's file and the release of its lock leaves the finished case's
    # lock, which the rerun never needs to break (it reuses the file)
    locked = len([p for p in store.glob("*.lock") if not p.with_suffix(".nc").exists()])
    assert locked <= 1
    with caplog.at_level(logging.WARNING, logger="fipymodel"):
        assert main(args) == 0
    assert f"{done} reused" in capsys.readouterr().out
    assert ("removed the stale lock" in caplog.text) == (locked == 1)   # its holder is gone
    resumed = xr.load_dataset(out)
    assert resumed.attrs["cases_run"] == 4 - done and resumed.attrs["cases_reused"] == done
    for var in ("vx", "vy", "p", "J", "iterations", "converged"):
        np.testing.assert_array_equal(resumed[var].values, study[var].values)


def test_zip_table_in_a_study_file(tmp_path):
    spec = tmp_path / "pairs.toml"
    spec.write_text('[scene]\nbase = "channel"\nn = 8\ngrinding = "compression-only"\n\n'
                    '[zip]\ndim = "pair"\neta0 = [0.01, 0.02]\neta_star = [0.1, 0.3]\n')
    out = tmp_path / "pairs.nc"
    assert main(["study", str(spec), "--out", str(out), "--quiet", "--workers", "1"]) == 0
    ds = xr.load_dataset(out)
    assert ds["J"].dims == ("pair", "y", "x") and list(ds["eta0"].values) == [0.01, 0.02]
    assert (tmp_path / "pairs.nc.cases").is_dir()
