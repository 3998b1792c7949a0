"""The command line as people expect it: --version, scene, refusing a study without a
case, never replacing an image silently, --fps, VTK vectors and field data, colour maps
and axis labels, scene files named after their file, a polygon's outlet checked, the
quick work-precision run of the paper problem (one small result of each kind, n = 20)."""

import pathlib
import platform

import fipy
import meshio
import numpy as np
import pytest
import xarray as xr
from PIL import Image

import fipymodel as fm
from fipymodel import plotting
from fipymodel.cli import main

STUDIES = pathlib.Path(__file__).parents[1] / "studies"
#: a funnel-like polygon whose straight part is H1 = 0.6 (walls at 53 degrees)
POLYGON = [[-0.2, 0.0], [0.2, 0.0], [0.5, 0.4], [0.5, 1.0], [-0.5, 1.0], [-0.5, 0.4]]


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """A steady channel, a transient channel (2 snapshots) and a study over eta0 (2 cases)."""
    folder = tmp_path_factory.mktemp("results")
    base = fm.scene("channel", n=20)
    fm.solve(base).to_netcdf(folder / "steady.nc")
    fm.solve(base.replace(transient=True, t_end=0.2, dt=0.05, snapshots=(0.1, 0.2))
             ).to_netcdf(folder / "transient.nc")
    fm.sweep(base, eta0=[1.0, 2.0], workers=1, progress=False).to_netcdf(folder / "study.nc")
    return {name: folder / f"{name}.nc" for name in ("steady", "transient", "study")}


def saved_figures(monkeypatch) -> list:
    figures, real_save = [], plotting.save
    monkeypatch.setattr(plotting, "save",
                        lambda fig, path: (figures.append(fig), real_save(fig, path))[1])
    return figures


# 1 ---------------------------------------------------------------------------------

def test_version_names_fipymodel_fipy_and_python(capsys):
    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"fipymodel {fm.__version__} ")
    assert f"FiPy {fipy.__version__}" in out and f"Python {platform.python_version()}" in out
    from fipymodel import version
    assert version.__version__ == fm.__version__


# 2 ---------------------------------------------------------------------------------

def test_scene_prints_or_writes_the_scene_that_reruns_a_result(results, tmp_path, monkeypatch,
                                                                capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["scene", str(results["steady"])]) == 0
    text = capsys.readouterr().out
    assert fm.scene_from_toml(text=text) == fm.scene("channel", n=20)
    assert main(["scene", str(results["steady"]), "--out", "again.toml"]) == 0
    assert "written again.toml: fipymodel run again.toml" in capsys.readouterr().out
    assert pathlib.Path("again.toml").read_text() == text
    assert main(["scene", str(results["steady"]), "--out", "again.toml"]) == 0
    assert "(replaced the existing file)" in capsys.readouterr().out      # never silently
    assert main(["scene", str(results["steady"]), "--out", "again.txt"]) == 2
    assert "must end in .toml" in capsys.readouterr().err
    xr.Dataset({"a": ("x", [1.0, 2.0])}).to_netcdf("other.nc")
    assert main(["scene", "other.nc"]) == 2
    assert "'other.nc' is not a fipymodel result" in capsys.readouterr().err
    assert main(["scene", "again.toml"]) == 2                            # not netCDF
    assert "cannot read 'again.toml' as a netCDF result" in capsys.readouterr().err


# 3 ---------------------------------------------------------------------------------

def test_plot_and_animate_refuse_a_study_without_a_case(results, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    for command in ("plot", "animate"):
        assert main([command, str(results["study"]), "--out", f"s.{command}.gif"
                     if command == "animate" else "s.png"]) == 2
        assert "holds 2 cases (eta0 = 1, 2); choose one" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())                                   # nothing written
    assert main(["plot", str(results["study"]), "--sel", "eta0=2", "--out", "s.png"]) == 0
    assert pathlib.Path("s.png").is_file()


# 4 ---------------------------------------------------------------------------------

def test_plot_never_replaces_an_image_silently(results, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    nc = tmp_path / "steady.nc"
    nc.write_bytes(results["steady"].read_bytes())
    assert main(["plot", "steady.nc"]) == 0
    assert capsys.readouterr().out.strip() == "written steady.png"
    first = pathlib.Path("steady.png").read_bytes()
    assert main(["plot", "steady.nc", "--field", "vy"]) == 0               # a free name
    assert ("written steady-1.png (steady.png exists and is kept; --out names the file)"
            in capsys.readouterr().out)
    assert pathlib.Path("steady.png").read_bytes() == first
    assert main(["plot", "steady.nc", "--out", "steady.png"]) == 0         # named: replaced
    assert "written steady.png (replaced the existing file)" in capsys.readouterr().out


# 5 ---------------------------------------------------------------------------------

def test_animate_fps(results, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["animate", str(results["transient"]), "--out", "t.gif", "--fps", "10"]) == 0
    assert "written t.gif (2 frames), 10 frames per second" in capsys.readouterr().out
    with Image.open("t.gif") as gif:
        assert gif.n_frames == 2 and gif.info["duration"] == 100          # ms per frame
    for bad in ("0", "-2"):
        assert main(["animate", str(results["transient"]), "--out", "u.gif", "--fps", bad]) == 2
        assert "frames per second must be a positive number" in capsys.readouterr().err
    assert not pathlib.Path("u.gif").exists()


# 6 ---------------------------------------------------------------------------------

def test_vtk_has_the_velocity_vector_and_field_data(results, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["export", str(results["steady"]), "--vtk", "s.vtu"]) == 0
    ds = fm.open_result(results["steady"]).load()
    mesh = meshio.read("s.vtu")
    (velocity,) = mesh.cell_data["velocity"]
    (vx,), (vy,) = mesh.cell_data["vx"], mesh.cell_data["vy"]
    assert velocity.shape == (int(ds["mask"].sum()), 3)
    np.testing.assert_array_equal(velocity, np.column_stack([vx, vy, np.zeros_like(vx)]))
    data = {k: float(np.ravel(v)[0]) for k, v in mesh.field_data.items()}
    assert data["n"] == 20 and data["eta0"] == 1.0 and data["L0"] == 0.5 and "time" not in data
    assert "viscosity" not in data and "inertia" not in data               # not numbers
    assert main(["export", str(results["transient"]), "--vtk", "t.vtu"]) == 0
    times = [float(meshio.read(f"t_{k:04d}.vtu").field_data["time"][0]) for k in (0, 1)]
    assert times == [0.1, 0.2]
    assert main(["export", str(results["study"]), "--vtk", "c.vtu", "--sel", "eta0=2"]) == 0
    assert float(meshio.read("c.vtu").field_data["eta0"][0]) == 2.0        # the case's value


# 7 ---------------------------------------------------------------------------------

def test_colour_maps_by_sign_and_axis_labels(results, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    figures = saved_figures(monkeypatch)
    ds = fm.open_result(results["steady"]).load()
    # the channel's p is 0 to round-off: a p of one sign, 1 + y in the medium
    ds = ds.assign(p=(1.0 + ds["y"] + 0 * ds["p"]).where(ds["mask"] == 1))
    ds.to_netcdf("positive_p.nc")
    p = ds["p"].values
    maps = {}
    for field in ("vx", "vy", "p", "speed", "eta"):
        assert main(["plot", "positive_p.nc", "--field", field, "--out", f"{field}.png"]) == 0
        ax = figures[-1].axes[0]
        maps[field] = ax.collections[0]
        assert (ax.get_xlabel(), ax.get_ylabel()) == ("x", "y")          # units 1: none
    assert maps["vx"].cmap.name == "RdBu_r" and maps["vx"].norm(0.0) == 0.5
    assert maps["vx"].norm.vmin == -maps["vx"].norm.vmax
    for field in ("p", "speed", "eta"):
        assert maps[field].cmap.name == "viridis", field
    assert maps["p"].norm.vmin == np.nanmin(p)
    # p of both signs is diverging, centred on 0
    shifted = ds.assign(p=ds["p"] - float(ds["p"].mean()))
    mesh = plotting.field_map(shifted, "p").collections[0]
    assert mesh.cmap.name == "RdBu_r" and mesh.norm(0.0) == 0.5
    # units other than 1 are shown
    metres = ds.assign_coords(x=ds["x"].assign_attrs(units="m"))
    assert plotting.field_map(metres, "J" if "J" in ds else "vy").get_xlabel() == "x [m]"


# 8 ---------------------------------------------------------------------------------

def test_scene_file_is_named_after_its_file(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    pathlib.Path("slow-flow.toml").write_text('base = "channel"\neta0 = 2.0\nn = 20\n')
    assert main(["describe", "slow-flow.toml"]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first.startswith("scene slow-flow: scene file slow-flow.toml: channel with eta0=2.0 (")
    assert fm.scene_from_toml("slow-flow.toml").name == "slow-flow"
    pathlib.Path("named.toml").write_text('base = "channel"\nname = "mine"\nn = 20\n')
    assert fm.scene_from_toml("named.toml").name == "mine"
    assert fm.scene_from_toml(text='base = "paper"\nlam = 0.2').name == "paper+lam=0.2"
    assert fm.scene_from_toml(text='base = "paper"\nn = 20').name == "paper"


# 9 ---------------------------------------------------------------------------------

def test_polygon_outlet_is_checked_and_sets_H1(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    pathlib.Path("poly.toml").write_text(f'base = "paper"\nn = 20\nshape = {POLYGON}\n')
    assert main(["describe", "poly.toml", "--n", "23"]) == 2
    err = capsys.readouterr().err
    assert ("grid n=23 misrepresents the shape: the outlet is 0.3913 wide on the grid "
            "instead of 0.4") in err and "Nearest good n: n=20 and n=30" in err
    assert main(["describe", "poly.toml", "--n", "23", "--set", "allow_inexact_grid=true"]) == 0
    capsys.readouterr()
    assert main(["run", "poly.toml", "--quiet", "--out", "poly.nc"]) == 0
    err = capsys.readouterr().err
    assert err.count("fipymodel: warning:") == 1 and "shape sets H1=0.6" in err   # once
    assert fm.open_result("poly.nc").attrs["H1"] == 0.6


def test_polygon_of_the_funnel_is_checked_as_the_funnel():
    from fipymodel.geometry.gridcheck import is_good_n
    from fipymodel.geometry.polygon import Polygon
    funnel = fm.Funnel(H=1.0, L=0.5, L0=0.1, H1=0.3)            # walls flatter than 45 degrees
    polygon = Polygon([(-0.1, 0.0), (0.1, 0.0), (0.5, 0.7), (0.5, 1.0), (-0.5, 1.0),
                       (-0.5, 0.7)])
    assert [n for n in range(10, 80) if is_good_n(funnel, n) != is_good_n(polygon, n)] == []


# 10 --------------------------------------------------------------------------------

def test_work_precision_quick_paper_runs(tmp_path, monkeypatch, capsys):
    """The paper problem needs three grids (Richardson): the quick run gives it its own
    (n = 10, 20, 40), and a run with no finite error writes its netCDF without a figure
    (the solves are replaced by a fake of the same shape: the real run takes 20 s)."""
    monkeypatch.syspath_prepend(str(STUDIES))
    import work_precision
    solved = []

    def fake(n, solver="coupled"):
        solved.append((n, solver))
        return {"outflow": 0.26 + 1.0 / n ** 2, "max_p": 0.7 - 1.0 / n}, 0.01 * n

    monkeypatch.setattr(work_precision, "paper_quantities", fake)
    ds = work_precision.main(["--quick", "--problems", "paper", "--out-dir", str(tmp_path),
                              "--repeat", "1"])
    assert sorted(set(solved)) == [(10, "coupled"), (20, "coupled"), (40, "coupled")]
    assert list(ds["n"].values) == [10, 20, 40] and (tmp_path / "work_precision.png").is_file()
    np.testing.assert_allclose(ds["error"].sel(case="paper-outflow/coupled", n=40),
                               (1 / 40 ** 2) / (0.26), rtol=1e-6)   # order 2, exact
    monkeypatch.setattr(work_precision, "paper_quantities",
                        lambda n, solver="coupled": ({"outflow": 0.26 + (n % 3) / n,
                                                      "max_p": 1.0 + n}, 0.1))
    (tmp_path / "work_precision.png").unlink()
    work_precision.main(["--quick", "--problems", "paper", "--out-dir", str(tmp_path),
                         "--repeat", "1"])
    assert "no case has a finite error" in capsys.readouterr().out
    assert (tmp_path / "work_precision.nc").is_file()
    assert not (tmp_path / "work_precision.png").exists()
