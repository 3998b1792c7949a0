"""Bad input ends in one line on stderr and exit code 2, never a traceback."""

import subprocess
import sys
import time

import numpy as np
import pytest
import xarray as xr

import fipymodel as fm
from fipymodel.geometry import memory
from fipymodel.cli import main


def one_line_error(capsys, argv) -> str:
    """Run the CLI; assert exit 2 and a single 'fipymodel: error:' line; return it."""
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("fipymodel: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    return err


@pytest.mark.parametrize("argv, words", [
    (["describe", "--set", "n=nan"], "n=nan must be finite"),
    (["describe", "--set", "max_iterations=inf"], "max_iterations=inf must be finite"),
    (["describe", "--set", "n=1e400"], "n=inf must be finite"),
    (["describe", "--set", "dt_max=0.0001"], "dt_max=0.0001 is below dt=0.001"),
    (["describe", "--set", "n=30", "--n", "40"], "n is given twice with different values: "
                                                 "--set n=30 and --n 40"),
    (["describe", "--set", "lam=0.1", "--set", "lam=0.2"], "lam is given twice"),
    (["describe", "--n", "-5"], "n=-5 is out of range"),
    (["describe", "--set", "n=23"], "Nearest good n: n=20 and n=30"),
    (["describe", "nosuchscene"], "unknown scene 'nosuchscene'"),
])
def test_bad_values(argv, words, capsys):
    assert words in one_line_error(capsys, argv)


def test_same_n_twice_is_fine(capsys):
    assert main(["describe", "--set", "n=30", "--n", "30"]) == 0


def test_n_4000_is_refused_by_its_memory_estimate_before_allocating(capsys):
    t0 = time.perf_counter()
    err = one_line_error(capsys, ["run", "paper", "--n", "4000", "--quiet"])
    assert time.perf_counter() - t0 < 20          # no 16-million-cell mesh was built
    assert "n=4000" in err and "needs an estimated" in err and "GB" in err


def test_memory_check_happens_at_model_build(monkeypatch):
    """Not only in the CLI: fm.Model refuses, naming the estimate, before the mesh exists."""
    monkeypatch.setattr(memory, "available_bytes", lambda: 0.3e9)
    fm.Model(fm.scene("paper", n=50))                          # 0.25 GB estimated: fits
    # (the direct path named: auto would take the iterative one, which fits: test_iterative.py)
    with pytest.raises(memory.InsufficientMemoryError, match=r"n=100 \(9,070 cells\) needs an "
                                                              r"estimated 0.41 GB to solve \(0.204 GB \+ 0.97-1.71 kB x N log2 N"):
        fm.Model(fm.scene("paper", n=100, linear_solver="superlu"))


def test_memory_estimate_matches_the_measured_peaks():
    """Peaks of `/usr/bin/time -v fipymodel run paper --n N` (SuperLU, nested dissection,
    at 4388245, the full Jacobian factorised): 0.246, 0.411, 1.138 GB at n = 50, 100, 200 and
    2.62 GB at n = 400 (compact Jacobian, --set linear_solver=superlu)."""
    for cells, peak in ((2260, 0.246e9), (9070, 0.411e9), (36340, 1.138e9), (145480, 2.62e9)):
        assert memory.estimate_peak_bytes(cells) == pytest.approx(peak, rel=0.03)
    # those peaks are the full Jacobian's factorisation, which the direct path now makes only
    # when GMRES fails on the compact preconditioner; without that fallback (b0cf4e5): 0.250,
    # 0.409, 0.808 GB, at most the estimate plus its 3 % fit error
    for cells, peak in ((2260, 0.250e9), (9070, 0.409e9), (36340, 0.808e9)):
        assert peak <= 1.03 * memory.estimate_peak_bytes(cells)


@pytest.mark.parametrize("content, words", [
    (b"\x00\x01\xff\xfebinary", "is not UTF-8 text"),
    ("base = 'paper'\n# caf\u00e9\n".encode("latin-1"), "is not UTF-8 text"),
    (b"", "sets nothing"),
    (b"# only a comment\n", "sets nothing"),
    (b"n = [1, 2]\n", "must be a number"),
    (b"base = [\"paper\"]\n", "is not a built-in scene"),
    (b"n = 1979-05-27\n", "must be a number"),
    (b"inertia = \"yes\"\n", "must be true or false"),
])
def test_bad_scene_files(tmp_path, capsys, content, words):
    path = tmp_path / "bad.toml"
    path.write_bytes(content)
    assert words in one_line_error(capsys, ["describe", str(path)])


def test_a_directory_is_not_a_scene_file(tmp_path, capsys):
    (tmp_path / "dir.toml").mkdir()
    assert "is a directory" in one_line_error(capsys, ["describe", str(tmp_path / "dir.toml")])


def test_a_byte_order_mark_is_accepted(tmp_path, capsys):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbfbase = \"channel\"\nn = 20\n")
    assert as_channel(fm.scene_from_toml(path), "bom") == fm.scene("channel", n=20)
    assert main(["describe", str(path)]) == 0


def test_a_file_name_with_an_equals_sign_is_a_file(tmp_path, capsys):
    path = tmp_path / "lam=0.2.toml"
    path.write_text('base = "channel"\nn = 20\n')
    assert as_channel(fm.scene_from_toml(str(path)), "lam=0.2") == fm.scene("channel", n=20)
    assert main(["describe", str(path)]) == 0
    assert "scene lam=0.2: scene file lam=0.2.toml: channel (" in capsys.readouterr().out


def as_channel(scene, stem):
    """``scene``, named after its file ``stem``, renamed as the built-in channel."""
    assert scene.name == stem                         # a scene file is named after its file
    return scene.replace(name="channel", description=fm.SCENES["channel"].description)


def test_text_is_given_by_keyword():
    assert fm.scene_from_toml(text='base = "channel"\nn = 20\n') == fm.scene("channel", n=20)
    with pytest.raises(fm.ParameterError, match="not both or neither"):
        fm.scene_from_toml()


def test_overrides_reach_a_scene_file_before_its_grid_is_checked(tmp_path, capsys):
    path = tmp_path / "odd.toml"
    path.write_text("n = 23\n")
    one_line_error(capsys, ["describe", str(path)])
    assert main(["describe", str(path), "--n", "20"]) == 0


@pytest.fixture(scope="module")
def result_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("plot") / "r.nc"
    fm.solve(fm.scene("funnel-newtonian", n=20)).to_netcdf(path)
    return path


def test_plot_of_a_netcdf_that_is_not_a_result(tmp_path, capsys):
    other = tmp_path / "other.nc"
    xr.Dataset({"a": ("t", np.arange(3.0))}).to_netcdf(other)
    err = one_line_error(capsys, ["plot", str(other)])
    assert "is not a fipymodel result" in err and "its variables: a" in err


@pytest.mark.parametrize("name, words", [("p.xyz", "(extension .xyz)"), ("p", "(extension (none))")])
def test_plot_to_an_unsupported_extension_names_the_supported_ones(result_file, tmp_path, capsys,
                                                                   name, words):
    err = one_line_error(capsys, ["plot", str(result_file), "--out", str(tmp_path / name)])
    assert words in err and ".png" in err and ".pdf" in err and ".svg" in err


def test_plot_to_a_directory(result_file, tmp_path, capsys):
    assert "is a directory; give a file name" in one_line_error(
        capsys, ["plot", str(result_file), "--out", str(tmp_path)])


def test_plot_writes_a_supported_extension(result_file, tmp_path, capsys):
    out = tmp_path / "map.pdf"
    assert main(["plot", str(result_file), "--out", str(out)]) == 0
    assert out.stat().st_size > 0


def test_plot_into_a_missing_folder_is_refused_as_by_run(result_file, tmp_path, capsys):
    out = tmp_path / "sub" / "map.pdf"
    assert "the folder" in one_line_error(capsys, ["plot", str(result_file), "--out", str(out)])
    assert not out.parent.exists()


@pytest.mark.parametrize("args, words", [
    (["describe", "--set", "n=nan"], "n=nan must be finite"),
    (["run", "--n", "4000", "--quiet"], "needs an estimated"),
])
def test_real_process_exits_2_with_one_line(args, words):
    r = subprocess.run([sys.executable, "-m", "fipymodel.cli", *args], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 2 and words in r.stderr
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr


@pytest.mark.parametrize("target, words", [("missing/scene.toml", "does not exist"),
                                           (".", "is a directory")])
def test_save_scene_into_a_bad_place_is_refused_before_solving(target, words, tmp_path,
                                                               monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    err = one_line_error(capsys, ["run", "channel", "--n", "10", "--quiet",
                                  "--save-scene", target])
    assert "--save-scene" in err and words in err
