"""Result files are written atomically: a failed or killed write leaves the previous file."""

import collections
import errno
import os
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

from fipymodel.output import storage
from fipymodel.cli import main
from fipymodel.output.storage import OutputError, write_netcdf


def _dataset(value: float, size: int = 1000) -> xr.Dataset:
    return xr.Dataset({"a": ("x", np.full(size, value))}, attrs={"version": value})


def _half_written_then(exc):
    """A to_netcdf that writes half a file, then fails like ``exc``."""
    original = xr.Dataset.to_netcdf

    def to_netcdf(self, path, *args, **kwargs):
        original(self, path, *args, **kwargs)
        with open(path, "r+b") as fh:
            fh.truncate(os.path.getsize(path) // 2)
        raise exc
    return to_netcdf


@pytest.fixture
def good_file(tmp_path):
    path = tmp_path / "result.nc"
    write_netcdf(_dataset(1.0), path)
    return path


def test_the_new_file_replaces_the_old_one(good_file):
    write_netcdf(_dataset(2.0), good_file)
    assert xr.load_dataset(good_file).attrs["version"] == 2.0
    assert sorted(p.name for p in good_file.parent.iterdir()) == ["result.nc"]


def test_a_failed_write_keeps_the_previous_file_and_leaves_no_partial_one(good_file, monkeypatch):
    monkeypatch.setattr(xr.Dataset, "to_netcdf", _half_written_then(RuntimeError("HDF error")))
    with pytest.raises(RuntimeError, match="HDF error"):
        write_netcdf(_dataset(2.0), good_file)
    xr.testing.assert_identical(xr.load_dataset(good_file), _dataset(1.0))
    assert sorted(p.name for p in good_file.parent.iterdir()) == ["result.nc"]


def test_a_killed_write_keeps_the_previous_file(good_file):
    """SIGKILL after half the file is written: the target is untouched; the temporary file,
    whose writer is gone, is removed by the next write."""
    script = (
        "import os, signal, numpy as np, xarray as xr\n"
        "from fipymodel.output import storage\n"
        "original = xr.Dataset.to_netcdf\n"
        "def to_netcdf(self, path, *a, **k):\n"
        "    original(self, path, *a, **k)\n"
        "    with open(path, 'r+b') as fh: fh.truncate(os.path.getsize(path) // 2)\n"
        "    os.kill(os.getpid(), signal.SIGKILL)\n"
        "xr.Dataset.to_netcdf = to_netcdf\n"
        f"storage.write_netcdf(xr.Dataset({{'a': ('x', np.zeros(1000))}}), {str(good_file)!r})\n")
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True)
    assert proc.returncode == -9, proc.stderr
    xr.testing.assert_identical(xr.load_dataset(good_file), _dataset(1.0))
    leftovers = [p for p in good_file.parent.iterdir() if p.name.endswith(".part")]
    assert len(leftovers) == 1
    write_netcdf(_dataset(3.0), good_file)
    assert sorted(p.name for p in good_file.parent.iterdir()) == ["result.nc"]


@pytest.mark.parametrize("failure", ["errno", "hdf-error-on-a-full-disk"])
def test_a_full_disk_says_no_space_left(good_file, monkeypatch, failure):
    if failure == "errno":
        exc = OSError(errno.ENOSPC, "No space left on device")
    else:                                  # HDF5 reports no errno: judged by the free space
        exc = RuntimeError("NetCDF: HDF error")
        usage = collections.namedtuple("usage", "total used free")(10**9, 10**9 - 1000, 1000)
        monkeypatch.setattr(storage.shutil, "disk_usage", lambda _: usage)
    monkeypatch.setattr(xr.Dataset, "to_netcdf", _half_written_then(exc))
    with pytest.raises(OutputError, match=f"no space left on device writing {good_file}") as err:
        write_netcdf(_dataset(2.0), good_file)
    assert err.value.errno == errno.ENOSPC
    xr.testing.assert_identical(xr.load_dataset(good_file), _dataset(1.0))


def test_run_out_on_a_full_disk_exits_2_and_keeps_the_previous_file(good_file, monkeypatch, capsys):
    exc = OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(xr.Dataset, "to_netcdf", _half_written_then(exc))
    assert main(["run", "channel", "--n", "8", "--quiet", "--out", str(good_file)]) == 2
    err = capsys.readouterr().err
    assert f"no space left on device writing {good_file}" in err and "Traceback" not in err
    xr.testing.assert_identical(xr.load_dataset(good_file), _dataset(1.0))


@pytest.mark.parametrize("command", [["run", "channel", "--n", "8"], ["study", "SPEC"]])
@pytest.mark.parametrize("where, message", [
    ("missing/result.nc", "the folder '{tmp}/missing' does not exist; create it first"),
    (".", "'{tmp}/.' is a directory; give a file name"),
])
def test_out_that_cannot_be_written_exits_2_before_solving(tmp_path, capsys, monkeypatch,
                                                           command, where, message):
    spec = tmp_path / "spec.toml"
    spec.write_text('[scene]\nbase = "channel"\nn = 8\n[sweep]\neta0 = [1.0, 2.0]\n')
    import fipymodel.runner as solve_module
    monkeypatch.setattr(solve_module, "solve", lambda *a, **k: pytest.fail("solved"))
    args = [str(spec) if a == "SPEC" else a for a in command]
    assert main([*args, "--quiet", "--out", f"{tmp_path}/{where}"]) == 2
    err = capsys.readouterr().err
    assert message.format(tmp=tmp_path) in err and "Permission denied" not in err
    assert not (tmp_path / "missing").exists()


def test_a_store_that_is_a_file_exits_2(tmp_path, capsys):
    spec = tmp_path / "spec.toml"
    spec.write_text('[scene]\nbase = "channel"\nn = 8\n[sweep]\neta0 = [1.0, 2.0]\n')
    (tmp_path / "store").write_text("")
    assert main(["study", str(spec), "--quiet", "--out", str(tmp_path / "o.nc"),
                 "--store", str(tmp_path / "store")]) == 2
    assert "the case store" in capsys.readouterr().err and not (tmp_path / "o.nc").exists()
