"""Hostile and careless file arguments (the file cases of the hostile-input report): nothing
is destroyed, and every bad path ends in one clear line on stderr, no traceback.

Each test is named after its case id.  A full disk is faked by making the writer fail
with ENOSPC after writing half its file; a read-only folder by EROFS from the writer
(root ignores permission bits).  One small result (paper, n = 10) is solved once.
"""

import errno
import os
import pathlib
import stat
import subprocess
import sys
import types

import numpy as np
import pytest
import xarray as xr

import fipymodel as fm
from fipymodel import runner
from fipymodel.cli import _default_out, main
from fipymodel.output import storage
from fipymodel.scenes.files import scene_attribute, study_from_toml
from fipymodel.solvers.linear import available_backends

SCENE_FILES = {                                          # the report's fixtures, inline
    "nl_desc": 'base = "paper"\nn = 10\ndescription = """two\nlines"""\n',
    "nl_law": 'base = "paper"\nn = 10\nviscosity = """(eta0\n + (eta_star - eta0)*'
              'exp(-lam*(J - 1)))"""\n',
    "ctl_name": 'base = "paper"\nn = 10\nname = "tab\\there\\u0001ctl"\n',
}
STUDY = '[scene]\nbase = "paper"\nn = 10\n[sweep]\nlam = [0.1]\n'


@pytest.fixture(scope="module")
def steady():
    return fm.solve(fm.scene("paper", n=10))


@pytest.fixture(scope="module")
def files(steady, tmp_path_factory):
    """good.nc (the steady result) and tr.nc (it at two times, as a transient's file)."""
    folder = tmp_path_factory.mktemp("results")
    steady.to_netcdf(folder / "good.nc")
    fields = [v for v in steady.data_vars if v != "mask" and {"y", "x"} <= set(steady[v].dims)]
    transient = steady.copy()
    for name in fields:
        transient[name] = steady[name].expand_dims(time=[0.0, 1.0])
    transient.to_netcdf(folder / "tr.nc")
    return folder


@pytest.fixture
def here(tmp_path, monkeypatch, files):
    """An empty folder as the current one, with copies of good.nc and tr.nc."""
    monkeypatch.chdir(tmp_path)
    for name in ("good.nc", "tr.nc"):
        (tmp_path / name).write_bytes((files / name).read_bytes())
    return tmp_path


@pytest.fixture
def no_solve(monkeypatch):
    """A run that gets past its checks stops here (exit 2), instead of solving."""
    def stop(*args, **kwargs):
        raise fm.ParameterError("reached the solve")
    monkeypatch.setattr(runner, "solve", stop)


def error_line(capsys, argv, code=2) -> str:
    """Run the CLI; assert the exit code and one 'fipymodel: error:' line; return it."""
    assert main(argv) == code
    err = capsys.readouterr().err
    assert err.startswith("fipymodel: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    return err


def half_then_fail(monkeypatch, owner, name, error, path_arg=0):
    """Make ``owner.name`` write half its file (the ``path_arg``-th argument, or a keyword
    ``fp``/``filename``), then raise ``error``: a full disk (ENOSPC) or a read-only one."""
    original = getattr(owner, name)

    def failing(*args, **kwargs):
        original(*args, **kwargs)
        path = args[path_arg]
        with open(path, "r+b") as fh:
            fh.truncate(os.path.getsize(path) // 2)
        raise error
    monkeypatch.setattr(owner, name, failing)


def enospc():
    return OSError(errno.ENOSPC, "No space left on device")


def only(folder, *names):
    assert sorted(p.name for p in folder.iterdir()) == sorted(names)


# -- DATA-LOSS ---------------------------------------------------------------------------

def test_o53_o51_export_on_a_full_disk_keeps_the_previous_vtu(here, capsys, monkeypatch):
    import meshio
    assert main(["export", "good.nc", "--vtk", "p.vtu"]) == 0
    before = (here / "p.vtu").read_bytes()
    half_then_fail(monkeypatch, meshio, "write", enospc())
    err = error_line(capsys, ["export", "good.nc", "--vtk", "p.vtu"])
    assert "no space left on device writing p.vtu" in err and "previous file" in err
    assert (here / "p.vtu").read_bytes() == before
    only(here, "good.nc", "tr.nc", "p.vtu")                   # no temporary file left


def test_o54_o52_plot_on_a_full_disk_keeps_the_previous_png(here, capsys, monkeypatch):
    from matplotlib.figure import Figure
    assert main(["plot", "good.nc", "--out", "p.png"]) == 0
    before = (here / "p.png").read_bytes()
    half_then_fail(monkeypatch, Figure, "savefig", enospc(), path_arg=1)
    err = error_line(capsys, ["plot", "good.nc", "--out", "p.png", "--field", "p",
                              "--streamlines"])
    assert "no space left on device writing p.png" in err
    assert (here / "p.png").read_bytes() == before
    only(here, "good.nc", "tr.nc", "p.png")


def test_o55_animate_on_a_full_disk_keeps_the_previous_gif(here, capsys, monkeypatch):
    assert main(["animate", "tr.nc", "--out", "a.gif", "--field", "p"]) == 0
    before = (here / "a.gif").read_bytes()
    assert before.startswith(b"GIF8")
    half_then_fail(monkeypatch, pathlib.Path, "write_bytes", enospc())
    err = error_line(capsys, ["animate", "tr.nc", "--out", "a.gif", "--field", "J"])
    assert "no space left on device writing a.gif" in err
    assert (here / "a.gif").read_bytes() == before
    only(here, "good.nc", "tr.nc", "a.gif")


def test_i04_a_partial_out_is_refused_without_resume(here, capsys, no_solve):
    partial = xr.load_dataset(here / "tr.nc")
    partial.attrs.update(complete=0, snapshots_done=1, snapshots_planned=3)
    partial.to_netcdf(here / "rk.nc")
    before = (here / "rk.nc").read_bytes()
    err = error_line(capsys, ["run", "paper-startup", "--n", "10", "--quiet", "--out", "rk.nc"])
    assert "'rk.nc' holds a partial transient (1 of 3 snapshots" in err
    assert "add --resume" in err and "choose another --out, or delete it" in err
    assert (here / "rk.nc").read_bytes() == before


def test_i04_a_complete_out_is_replaced_as_before(here, capsys):
    """The rule of run: an explicit --out FILE.nc that is complete is replaced (atomically)."""
    assert main(["run", "channel", "--n", "10", "--quiet", "--out", "good.nc"]) == 0
    assert xr.load_dataset(here / "good.nc").attrs["name"] == "channel"


@pytest.mark.parametrize("case, argv, words", [
    ("m17", ["run", "scene.toml", "--out", "scene.toml"],
     "--out 'scene.toml' is the scene file 'scene.toml' of this command"),
    ("m17", ["run", "scene.toml", "--out", "./sub/../scene.toml"], "is the scene file"),
    ("m18", ["study", "spec.toml", "--out", "spec.toml"],
     "--out 'spec.toml' is the study file 'spec.toml' of this command"),
    ("m19", ["run", "paper", "--out", "same.nc", "--save-scene", "same.nc"],
     "--out 'same.nc' and --save-scene 'same.nc' are the same file"),
    ("plot", ["plot", "good.nc", "--out", "./good.nc"], "is the result file 'good.nc'"),
    ("export", ["export", "good.nc", "--vtk", "good.nc"], "is the result file 'good.nc'"),
])
def test_m17_m18_m19_an_output_onto_an_input_is_refused(here, capsys, no_solve, case, argv,
                                                        words):
    (here / "scene.toml").write_text('base = "paper"\nn = 10\n')
    (here / "spec.toml").write_text(STUDY)
    (here / "sub").mkdir()
    before = {p.name: p.read_bytes() for p in here.iterdir() if p.is_file()}
    err = error_line(capsys, [*argv, "--quiet"] if argv[0] in ("run", "study") else argv)
    assert words in err and ("give another" in err or "give two names" in err)
    assert {p.name: p.read_bytes() for p in here.iterdir() if p.is_file()} == before


@pytest.mark.parametrize("case, make, kind", [
    ("m20", lambda p: os.mknod(p, stat.S_IFCHR | 0o666, os.makedev(1, 3)), "a character device"),
    ("m21", os.mkfifo, "a FIFO (named pipe)"),
])
@pytest.mark.parametrize("argv", [["run", "paper", "--n", "10", "--quiet", "--out"],
                                  ["plot", "good.nc", "--out"], ["export", "good.nc", "--vtk"],
                                  ["animate", "tr.nc", "--out"]])
def test_m20_m21_a_device_or_fifo_is_left_alone(here, capsys, no_solve, case, make, kind, argv):
    suffix = {"run": ".nc", "plot": ".png", "export": ".vtu", "animate": ".gif"}[argv[0]]
    target = here / f"special{suffix}"
    try:
        make(str(target))
    except PermissionError:
        pytest.skip("mknod needs root")
    err = error_line(capsys, [*argv, target.name])
    assert f"'{target.name}' is {kind}, not a regular file" in err
    assert (stat.S_ISCHR if case == "m20" else stat.S_ISFIFO)(os.stat(target).st_mode)


def test_m20_without_a_suffix_names_the_device_too(here, capsys, no_solve):
    os.mkfifo("myfifo")
    assert "is a FIFO" in error_line(capsys, ["run", "paper", "--quiet", "--out", "myfifo"])
    assert stat.S_ISFIFO(os.stat("myfifo").st_mode)


@pytest.mark.parametrize("argv, words", [
    (["run", "paper", "--out", "result.png"], "--out 'result.png' must end in .nc"),
    (["run", "paper", "--save-scene", "scene.txt"], "--save-scene 'scene.txt' must end in .toml"),
    (["study", "spec.toml", "--out", "study.toml"], "--out 'study.toml' must end in .nc"),
    (["animate", "tr.nc", "--out", "a.png"], "an animation is written as a GIF"),
    (["export", "good.nc", "--vtk", "a.vtk"], "must end in .vtu"),
    (["plot", "good.nc", "--out", "p.nc"], "(extension .nc)"),
])
def test_m23_an_output_with_the_wrong_extension_is_refused(here, capsys, no_solve, argv, words):
    (here / "spec.toml").write_text(STUDY)
    assert words in error_line(capsys, [*argv, "--quiet"] if argv[0] in ("run", "study")
                               else argv)
    only(here, "good.nc", "tr.nc", "spec.toml")


def test_m23_an_upper_case_suffix_is_fine(here, capsys, no_solve):
    assert "reached the solve" in error_line(capsys, ["run", "paper", "--quiet",
                                                      "--out", "R.NC"])


def test_m28_the_default_output_file_is_not_hidden():
    for name, expected in (("../../evil", "evil_n10.nc"), (".hidden", "hidden_n10.nc"),
                           ("...", "scene_n10.nc"), ("paper", "paper_n10.nc")):
        assert str(_default_out(types.SimpleNamespace(name=name, n=10))) == expected


# -- TRACEBACK -> a clear message ----------------------------------------------------------

def test_o48_plot_into_a_read_only_folder(here, capsys, monkeypatch):
    from matplotlib.figure import Figure
    (here / "ro").mkdir()
    half_then_fail(monkeypatch, Figure, "savefig",
                   OSError(errno.EROFS, "Read-only file system", "ro/p.png"), path_arg=1)
    err = error_line(capsys, ["plot", "good.nc", "--out", "ro/p.png"])
    assert "cannot write image 'ro/p.png': Read-only file system" in err
    only(here / "ro")


def test_o48_a_read_only_folder_is_named_before_writing(monkeypatch, tmp_path):
    monkeypatch.setattr(storage.os, "access", lambda *a: False)
    monkeypatch.setattr(storage, "_read_only", lambda folder: True)
    with pytest.raises(storage.OutputError, match="is on a read-only file system"):
        storage.check_output_path(tmp_path / "x.nc")


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="no /dev/full")
def test_i09_a_full_stdout_is_one_line_on_stderr():
    with open("/dev/full", "w") as full:
        r = subprocess.run([sys.executable, "-m", "fipymodel.cli", "parameters"], stdout=full,
                           stderr=subprocess.PIPE, text=True, timeout=120)
    assert r.returncode == 1
    assert r.stderr == ("fipymodel: error: cannot write to standard output: "
                        "No space left on device\n")


def test_i09_another_os_error_still_shows(monkeypatch):
    """Only stdout's failure becomes that line: an unexpected OSError is not hidden."""
    from fipymodel import cli

    def broken(args):
        raise OSError(errno.EACCES, "Permission denied", "somewhere")
    monkeypatch.setitem(cli.COMMANDS, "scenes", broken)
    with pytest.raises(PermissionError):
        main(["scenes"])


def test_o06_a_format_version_that_is_not_a_number(here, capsys):
    ds = xr.load_dataset("good.nc")
    ds.attrs["format_version"] = "two"
    ds.to_netcdf("fvstr.nc")
    err = error_line(capsys, ["plot", "fvstr.nc"])
    assert "'fvstr.nc' has format_version 'two', not a whole number" in err


@pytest.mark.parametrize("argv", [["plot", "onecol.nc"], ["export", "onecol.nc", "--vtk",
                                                          "onecol.vtu"]])
def test_o08_o09_a_result_cut_to_one_column(here, capsys, argv):
    xr.load_dataset("good.nc").isel(x=slice(0, 1)).to_netcdf("onecol.nc")
    err = error_line(capsys, argv)
    assert "1 cell(s) in x" in err and "at least 2 cells in x and in y" in err
    only(here, "good.nc", "tr.nc", "onecol.nc")


def test_o08_the_python_functions_say_it_too(steady):
    with pytest.raises(fm.ParameterError, match="at least 2 cells"):
        fm.plotting.field_map(steady.isel(x=slice(0, 1)), "p")


@pytest.mark.skipif("pardiso" in available_backends(), reason="pypardiso is installed")
def test_c03_pardiso_without_pypardiso(here, capsys):
    err = error_line(capsys, ["run", "paper", "--n", "10", "--quiet", "--set",
                              "linear_solver=pardiso", "--out", "c03.nc"])
    assert "linear backend 'pardiso' needs pypardiso: pip install 'fipymodel[fast]'" in err
    only(here, "good.nc", "tr.nc")


@pytest.mark.parametrize("case, make, words", [
    ("t26", lambda p: p.write_bytes(b"\xff\xfe[sweep]\n"), "is not UTF-8 text (byte 0"),
    ("t29", lambda p: p.mkdir(), "is a directory, not a TOML file"),
    ("nul", lambda p: p.write_bytes(STUDY.encode() + b"\0"), "holds NUL bytes"),
    ("netcdf", lambda p: p.write_bytes(open("good.nc", "rb").read()), "is a netCDF file"),
    ("missing", lambda p: None, "does not exist"),
])
def test_t26_t29_a_study_file_that_is_not_text(here, capsys, case, make, words):
    make(here / "study.toml")
    err = error_line(capsys, ["study", "study.toml", "--out", "x.nc", "--workers", "1",
                              "--quiet"])
    assert f"study file 'study.toml' {words}" in err
    assert not (here / "x.nc").exists()


# -- POOR messages ---------------------------------------------------------------------

def test_s55_a_result_given_as_the_scene(here, capsys):
    err = error_line(capsys, ["run", "good.nc", "--quiet"])
    assert "scene file 'good.nc' is a netCDF file (a fipymodel result?), not TOML" in err
    assert "attribute 'scene'" in err
    assert "fm.solve(fm.scene_from_attrs(fm.open_result('good.nc').attrs))" in err
    only(here, "good.nc", "tr.nc")


def test_t27_a_byte_order_mark_is_accepted_in_study_and_scene_files(tmp_path):
    (tmp_path / "study.toml").write_bytes(b"\xef\xbb\xbf" + STUDY.encode())
    base, axes, zipped, _ = study_from_toml(tmp_path / "study.toml")
    assert base == fm.scene("paper", n=10) and axes == {"lam": [0.1]} and not zipped
    (tmp_path / "scene.toml").write_bytes(b"\xef\xbb\xbfbase = 'paper'\nn = 10\n")
    read = fm.scene_from_toml(tmp_path / "scene.toml")
    paper = fm.scene("paper", n=10)                  # the file's scene is named after the file
    assert read.name == "scene" and read.replace(name="paper",
                                                 description=paper.description) == paper


def test_o07_a_result_reduced_to_its_mask(here, capsys):
    xr.load_dataset("good.nc")[["mask"]].to_netcdf("maskonly.nc")
    err = error_line(capsys, ["plot", "maskonly.nc"])
    assert "this result holds no field to draw or export" in err and "variables: mask" in err
    only(here, "good.nc", "tr.nc", "maskonly.nc")


def test_o27_export_refuses_a_missing_folder(here, capsys):
    err = error_line(capsys, ["export", "good.nc", "--vtk", "missing/p.vtu"])
    assert "the folder 'missing' does not exist" in err and not (here / "missing").exists()


# -- SILENT-WRONG ----------------------------------------------------------------------

@pytest.mark.parametrize("name", sorted(SCENE_FILES))
def test_s52_s53_s54_strings_with_newlines_and_control_characters_round_trip(name):
    scene = fm.scene_from_toml(text=SCENE_FILES[name])
    again = fm.scene_from_toml(text=fm.scene_to_toml(scene))
    assert again == scene
    attrs = {"scene": scene_attribute(scene), "fipymodel_version": fm.__version__}
    assert fm.scene_from_attrs(attrs) == scene


@pytest.mark.parametrize("text", ["two\nlines", "tab\there\u0001ctl", 'q"uote\\back\x7f\r\f\b',
                                  "caf\u00e9 \U0001f600", ""])
def test_s54_any_description_round_trips(text):
    scene = fm.scene("paper", n=10, description=text)
    assert fm.scene_from_toml(text=fm.scene_to_toml(scene)).description == text


def test_s52_save_scene_writes_a_file_that_runs_again(here, capsys, no_solve):
    (here / "nl_desc.toml").write_text(SCENE_FILES["nl_desc"])
    error_line(capsys, ["run", "nl_desc.toml", "--quiet", "--save-scene", "rt1.toml"])
    assert fm.scene_from_toml("rt1.toml") == fm.scene_from_toml("nl_desc.toml")


def test_m33_attributes_of_a_foreign_file_are_refused(tmp_path):
    xr.Dataset({"a": ("t", np.arange(3.0))}, attrs={"title": "x"}).to_netcdf(tmp_path / "f.nc")
    for attrs in (xr.open_dataset(tmp_path / "f.nc").attrs, {}):
        with pytest.raises(fm.ParameterError, match="not those of a fipymodel result"):
            fm.scene_from_attrs(attrs)


def test_m33_an_older_result_without_a_scene_attribute_still_reads(steady):
    attrs = {k: v for k, v in steady.attrs.items() if k != "scene"}
    assert fm.scene_from_attrs(attrs).n == 10


@pytest.mark.parametrize("kwargs, words", [
    (dict(text=123), r"text=\.\.\.\) takes the TOML text as a str, got int 123"),
    (dict(text=b"n = 10"), "got bytes"),
    (dict(path=12), r"takes a file path \(str or os.PathLike\), got int"),
])
def test_m34_scene_from_toml_of_the_wrong_type(kwargs, words):
    with pytest.raises(fm.ParameterError, match=words):
        fm.scene_from_toml(**kwargs)
