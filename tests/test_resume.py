"""Long transients lose nothing: the result file is rewritten after every snapshot,
and a killed run resumed with ``--resume`` ends with the uninterrupted run's file."""

import contextlib
import shutil
import signal
import subprocess
import sys
import time

import netCDF4
import numpy as np
import pytest

import fipymodel as fm
from fipymodel import runner
from fipymodel.cli import main
from fipymodel.output.checkpoint import checkpoint_from_result, resumable_result

#: a small start-up whose dt doubles from 0.01: five steps, four snapshots, about 1.5 s;
#: the snapshots after the second take two more steps (about 0.5 s) to kill it in
ARGS = ["paper-startup", "--n", "10", "--set", "dt=0.01", "--set", "t_end=0.16",
        "--set", "snapshots=0.02,0.04,0.08,0.16", "--quiet"]
SCENE = fm.scene("paper-startup", n=10, dt=0.01, t_end=0.16, snapshots=(0.02, 0.04, 0.08, 0.16))
#: fields of a resumed run against the uninterrupted one, relative to each field's
#: largest value.  The resumed run's first step factorises afresh where the
#: uninterrupted one preconditions GMRES with an older factorisation, and GMRES
#: stops at the inexact-Newton forcing term: the two Newton paths agree to
#: below the step tolerance 1e-8 (measured 4e-9), not bit for bit
RTOL = 1e-7


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """The run written by ``fipymodel run`` in this process, the march's checkpoints,
    and the file as it was after each snapshot (``whole.nc.1``, ...)."""
    path = tmp_path_factory.mktemp("whole") / "whole.nc"
    real, checkpoints = runner.march, []

    def recording(*args, on_snapshot, **kwargs):
        def both(checkpoint):
            checkpoints.append(checkpoint)
            on_snapshot(checkpoint)                 # writes the file
            shutil.copy(path, f"{path}.{checkpoint.snapshots_done}")
        return real(*args, on_snapshot=both, **kwargs)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(runner, "march", recording)
        assert main(["run", *ARGS, "--out", str(path)]) == 0
    return path, checkpoints


def _snapshots_done(path) -> int:
    with contextlib.suppress(OSError), netCDF4.Dataset(path) as nc:
        return int(nc.getncattr("snapshots_done"))
    return 0


@pytest.fixture(scope="module")
def killed(tmp_path_factory):
    """The file of a ``fipymodel run`` killed (SIGKILL) once its second snapshot was
    written: without --out, beside a file of the default name, which it keeps."""
    folder = tmp_path_factory.mktemp("killed")
    (folder / "paper-startup_n10.nc").write_text("someone's file")
    path = folder / "paper-startup_n10-1.nc"
    child = subprocess.Popen([sys.executable, "-m", "fipymodel.cli", "run", *ARGS], cwd=folder,
                             stdout=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while _snapshots_done(path) < 2 and child.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    child.send_signal(signal.SIGKILL)
    child.wait()
    assert (folder / "paper-startup_n10.nc").read_text() == "someone's file"
    kept = folder / "kept.nc"
    shutil.copy(path, kept)
    return kept


def _copy(path, tmp_path, name="run.nc"):
    return shutil.copy(path, tmp_path / name)


def _relative_differences(a, b) -> dict:
    """Largest difference of each float variable and snapshot, relative to its largest value
    (not the final residuals: round-off-level numbers that differ with the Newton path)."""
    out = {}
    for name in a.data_vars:
        if a[name].dtype.kind != "f" or name == "worst_residual":
            continue
        x, y = np.atleast_2d(a[name].values), np.atleast_2d(b[name].values)
        scale = np.nanmax(np.abs(x), axis=tuple(range(1, x.ndim)), keepdims=True)
        diff = np.abs(x - y) / np.where(scale > 0, scale, 1.0)
        out[name] = float(np.nanmax(diff)) if np.isfinite(x).any() else 0.0
        assert np.array_equal(np.isnan(x), np.isnan(y)), name
    return out


def test_the_killed_file_is_a_partial_result_that_opens_and_plots(killed, uninterrupted,
                                                                   tmp_path):
    """It holds the snapshots done when it was killed, equal to the uninterrupted run's."""
    with fm.open_result(killed) as ds:
        done = ds.attrs["snapshots_done"]
        assert 2 <= done < ds.attrs["snapshots_planned"] == 4 and ds.attrs["complete"] == 0
        assert ds.sizes["time"] == done and "resume_face_flux" in ds
        with fm.open_result(uninterrupted[0]) as whole:
            assert list(ds["time"].values) == list(whole["time"].values[:done])
            np.testing.assert_array_equal(ds["J"].values, whole["J"].values[:done])
            assert "resume_face_flux" not in whole and whole.attrs["complete"] == 1
    assert main(["plot", str(killed), "--out", str(tmp_path / "J.png")]) == 0
    assert (tmp_path / "J.png").stat().st_size > 0


def test_the_file_rebuilds_the_march_exactly(uninterrupted):
    """Fields (cells inside the mask), fluxes, records, counters and the controller's
    dt read back from a partial file equal the march's checkpoint, bit for bit."""
    model, times = fm.Model(SCENE), runner.snapshot_times(SCENE)
    for own in uninterrupted[1][:-1]:
        ds = resumable_result(f"{uninterrupted[0]}.{own.snapshots_done}", SCENE)
        read = checkpoint_from_result(ds, model, times)
        assert read.dt == own.dt and read.log == own.log and read.times == own.times
        assert repr(read.report) == repr(own.report)      # repr: exact floats, nan == nan
        for mine, theirs in zip(read.states, own.states, strict=True):
            assert set(mine.fields) == set(theirs.fields)
            for name in mine.fields:
                np.testing.assert_array_equal(mine[name], theirs[name], err_msg=name)
            np.testing.assert_array_equal(mine.flux, theirs.flux)


def test_a_killed_run_resumed_ends_with_the_uninterrupted_file(killed, uninterrupted, tmp_path):
    path = _copy(killed, tmp_path)
    assert main(["run", *ARGS, "--out", str(path), "--resume"]) == 0
    assert not list(tmp_path.glob(".*.part"))          # the killed write's temporary file
    with fm.open_result(uninterrupted[0]) as whole, fm.open_result(path) as resumed:
        differences = _relative_differences(whole, resumed)
        assert max(differences.values()) <= RTOL, differences
        for name in ("snapshot_reason", "steps_taken"):
            np.testing.assert_array_equal(resumed[name].values, whole[name].values, name)
        # the resumed run's first step factorises afresh where the uninterrupted one
        # reuses its kept factorisation: the inexact Newton steps may end one iteration
        # apart (measured: 13 and 17 against 14 and 18 in the last two snapshots)
        iterations = resumed["newton_iterations"].values - whole["newton_iterations"].values
        assert np.abs(iterations).max() <= 1, iterations
        assert (resumed["worst_residual"] <= resumed.attrs["tolerance"]).all()
        for key in ("steps", "largest_dt", "next_dt", "complete", "snapshots_done", "reason"):
            assert resumed.attrs[key] == whole.attrs[key], key
        assert set(resumed.variables) == set(whole.variables)
        with fm.open_result(killed) as partial:         # the killed run's line, then ours
            assert resumed.attrs["history"].splitlines()[0] == partial.attrs["history"]
        assert len(resumed.attrs["history"].splitlines()) == 2


def test_resume_refuses_a_file_of_another_scene(killed, tmp_path, capsys):
    path = _copy(killed, tmp_path)
    before = path.read_bytes()
    args = [a if a != "t_end=0.16" else "t_end=0.2" for a in ARGS]
    assert main(["run", *args, "--out", str(path), "--resume"]) == 2
    err = capsys.readouterr().err
    assert "its scene differs" in err and "t_end: file 0.16, requested 0.2" in err
    assert path.read_bytes() == before


def test_resume_of_a_complete_file_solves_nothing(uninterrupted, tmp_path, capsys):
    path = _copy(uninterrupted[0], tmp_path)
    before = path.read_bytes()
    assert main(["run", *ARGS, "--out", str(path), "--resume"]) == 0
    assert "is complete (4 snapshots, t = 0.16): nothing to resume" in capsys.readouterr().out
    assert path.read_bytes() == before
    assert fm.solve(SCENE, out=path, resume=True).attrs["complete"] == 1    # read, not solved


@pytest.mark.parametrize("argv, words", [
    (["paper", "--n", "10", "--out", "{tmp}/steady.nc", "--resume"],
     "cannot resume scene 'paper': it is steady"),
    ([*ARGS, "--out", "{tmp}/missing.nc", "--resume"], "missing.nc': it does not exist"),
    ([*ARGS, "--resume"], "--resume needs --out FILE.nc"),
])
def test_resume_is_refused_for_a_steady_scene_a_missing_file_or_no_file(argv, words, tmp_path,
                                                                        capsys):
    assert main(["run", *[a.format(tmp=tmp_path) for a in argv]]) == 2
    assert words in capsys.readouterr().err
    assert not list(tmp_path.iterdir())
