"""Datasets are self-describing and round-trip through netCDF; the CLI rejects bad input."""

import re
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

import fipymodel as fm
from fipymodel.cli import main


@pytest.fixture(scope="module")
def channel_ds():
    return fm.solve(fm.scene("channel", n=10))


def test_dataset_layout(channel_ds):
    ds = channel_ds
    assert ds["vy"].dims == ("y", "x") and (ds.sizes["y"], ds.sizes["x"]) == (10, 10)
    for name in ("vx", "vy", "p", "eta", "mask"):
        assert "long_name" in ds[name].attrs and ds[name].attrs["units"] == "1"
    for name in fm.PARAMETERS:
        assert name in ds.attrs, name
    assert ds.attrs["converged"] == 1 and ds.attrs["reason"] == "converged"
    assert ds.attrs["fipy_version"] and ds.attrs["fipymodel_version"] == fm.__version__
    assert ds.attrs["residual_continuity"] < 1e-8


def test_nan_outside_the_medium():
    ds = fm.solve(fm.scene("funnel-newtonian", n=10))
    outside = ds["mask"].values == 0
    assert outside.sum() == 100 - 88
    assert np.all(np.isnan(ds["p"].values[outside]))
    assert np.all(np.isfinite(ds["p"].values[~outside]))


def test_netcdf_round_trip(channel_ds, tmp_path):
    path = tmp_path / "r.nc"
    channel_ds.to_netcdf(path)
    back = xr.load_dataset(path)
    xr.testing.assert_identical(back, channel_ds)


def test_cli_run_writes_dataset(tmp_path, capsys):
    out = tmp_path / "c.nc"
    assert main(["run", "channel", "--n", "10", "--set", "eta0=2", "--set", "inertia=true",
                 "--out", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "converged" in text and "outflow" in text and "max |vy|" in text
    ds = xr.load_dataset(out)
    assert ds.attrs["eta0"] == 2.0 and ds.attrs["inertia"] == 1
    # Poiseuille: max |vy| = g L^2 / (2 eta0) within 2 % at n = 10
    assert ds.attrs["max_abs_vy"] == pytest.approx(0.907 * 0.25 / 4, rel=0.02)


@pytest.mark.parametrize("argv, words", [
    (["run", "nosuchscene"], "unknown scene 'nosuchscene'"),
    (["run", "channel", "--set", "viscosityy=1"], "unknown parameter 'viscosityy'"),
    (["run", "channel", "--set", "eta0=-1"], "eta0=-1.0 is out of range; allowed: (0.0"),
    (["run", "channel", "--set", "eta0=nan"], "eta0=nan must be finite"),
    (["run", "channel", "--set", "inertia=maybe"], "inertia='maybe' must be true or false"),
    (["run", "paper", "--n", "8"], "at least 4 are needed"),
    (["run", "paper", "--set", "eta_star=0.001"], "eta_star=0.001 is below eta0"),
    (["run", "paper", "--set", "L0=0.7"], "L0=0.7 must lie in (0, L=0.5]"),
    (["run", "paper", "--set", "solver=magic"], "solver='magic' is not allowed"),
])
def test_cli_bad_input(argv, words, capsys):
    assert main(argv) == 2
    assert words in capsys.readouterr().err


def test_scenes_listing(capsys):
    assert main(["scenes"]) == 0
    out = capsys.readouterr().out
    for name in fm.SCENES:
        assert name in out


def test_console_script_entry_point():
    r = subprocess.run([sys.executable, "-m", "fipymodel.cli", "scenes"], capture_output=True,
                       text=True, check=True)
    assert "paper" in r.stdout


def test_describe_lists_terms_by_need(capsys):
    assert main(["describe", "paper"]) == 0
    paper = capsys.readouterr().out
    assert "transpose viscous term" in paper.split("left out:")[0]
    assert "microinertia:" in paper and "UpwindConvectionTerm" in paper
    assert main(["describe", "funnel-newtonian"]) == 0
    newtonian = capsys.readouterr().out
    assembled, left_out = newtonian.split("left out:")
    assert "transpose viscous term" not in assembled and "grad eta" in left_out
    assert "microinertia:" not in assembled and "nothing is ground" in left_out
    assert "convection (v . grad) v: Stokes scene" in left_out


def test_assembled_momentum_terms_match_the_scene():
    steady = fm.Model(fm.scene("paper", n=20))
    state = steady.initial_state()
    assert steady.disc.momentum(state, steady.flow.eta_face(state)).terms == ["convection", "viscous"]
    stokes = fm.Model(fm.scene("funnel-newtonian", n=20))
    state = stokes.initial_state()
    assert stokes.disc.momentum(state, stokes.flow.eta_face(state)).terms == ["viscous"]
    assert stokes.balance("microinertia") is None and not stokes.flow.transpose_term
    transient = fm.Model(fm.scene("paper-startup", n=20))
    s = transient.initial_state("empty")
    assert transient.disc.momentum(s, transient.flow.eta_face(s), dt=0.01).terms[0] == "transient"


@pytest.mark.parametrize("name", list(fm.SCENES))
def test_every_built_in_scene_runs_from_the_cli(name, tmp_path, capsys):
    extra = ["--set", "t_end=0.2", "--set", "snapshots=0.1,0.2"] if fm.SCENES[name].transient else []
    out = tmp_path / f"{name}.nc"
    assert main(["run", name, "--n", "20", "--quiet", "--out", str(out), *extra]) == 0
    ds = xr.load_dataset(out)
    assert ds.attrs["converged"] == 1 and ds.attrs["name"] == name
    assert np.all(np.isfinite(ds["vy"].values[np.broadcast_to(ds["mask"].values == 1, ds["vy"].shape)]))


def test_run_without_out_names_the_file_and_never_overwrites(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "channel", "--n", "10", "--quiet"]) == 0
    assert "  written     channel_n10.nc\n" in capsys.readouterr().out
    first = (tmp_path / "channel_n10.nc").read_bytes()
    assert xr.load_dataset(tmp_path / "channel_n10.nc").attrs["n"] == 10
    for k in (1, 2):
        assert main(["run", "channel", "--n", "10", "--set", "eta0=2", "--quiet"]) == 0
        assert (f"written     channel_n10-{k}.nc (channel_n10.nc exists and is kept; "
                "--out FILE.nc names the file)") in capsys.readouterr().out
        assert xr.load_dataset(tmp_path / f"channel_n10-{k}.nc").attrs["eta0"] == 2.0
    assert (tmp_path / "channel_n10.nc").read_bytes() == first
    # an explicit --out replaces its file, as before
    (tmp_path / "mine.nc").write_text("old")
    assert main(["run", "channel", "--n", "10", "--quiet", "--out", "mine.nc"]) == 0
    assert xr.load_dataset(tmp_path / "mine.nc").attrs["name"] == "channel"
    assert sorted(p.name for p in tmp_path.iterdir()) == \
        ["channel_n10-1.nc", "channel_n10-2.nc", "channel_n10.nc", "mine.nc"]


def test_a_failed_default_write_leaves_no_empty_file(tmp_path, monkeypatch, capsys):
    import fipymodel.output.storage as storage
    from fipymodel.output.storage import OutputError

    def full_disk(ds, path, check=None):
        raise OutputError(f"no space left on device writing {path}")

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(storage, "write_netcdf", full_disk)
    assert main(["run", "channel", "--n", "10", "--quiet"]) == 2
    assert "no space left on device writing channel_n10.nc" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_top_level_help_lists_every_command(capsys):
    with pytest.raises(SystemExit):
        main(["no-such-command"])
    registered = re.search(r"invalid choice: '?no-such-command'? \(choose from (.*)\)",
                           capsys.readouterr().err).group(1)
    names = [name.strip(" '") for name in registered.split(",")]
    assert {"run", "study", "plot", "animate", "export"} <= set(names)
    with pytest.raises(SystemExit) as done:
        main(["--help"])
    assert done.value.code == 0
    text = capsys.readouterr().out
    listed = dict(re.findall(r"^    (\S+) +(\S.*)$", text, flags=re.MULTILINE))
    for name in names:
        assert listed.get(name), f"{name} has no line in fipymodel --help"
