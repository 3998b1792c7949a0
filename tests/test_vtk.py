"""VTK export: the files read back with meshio hold the medium's cells and every value exactly."""

import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest

import fipymodel as fm
from fipymodel.cli import main
from fipymodel.output.selection import grid_fields


@pytest.fixture(scope="module")
def steady():
    return {"channel": fm.solve(fm.scene("channel", n=10), progress=False),          # 0.05 s
            "paper": fm.solve(fm.scene("paper", n=10), progress=False)}              # 0.6 s


@pytest.fixture(scope="module")
def startup():
    return fm.solve(fm.scene("paper-startup", n=10, dt=0.01, adaptive_dt=False, t_end=0.03,
                             snapshots=(0.01, 0.02, 0.03)), progress=False)         # 1 s


@pytest.fixture(scope="module")
def study():
    return fm.sweep(fm.scene("channel", n=10), eta0=[1.0, 2.0], progress=False)    # 0.4 s


def cell_values(mesh: meshio.Mesh, ds):
    """Each cell's (j, i) in the Dataset from its centroid, after checking it is an h x h quad."""
    (block,) = mesh.cells
    assert block.type == "quad"
    corners = mesh.points[block.data]                                   # (cells, 4, 3)
    x, y = corners[..., 0], corners[..., 1]
    area = 0.5 * np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1)
    h = ds.attrs["h"]
    np.testing.assert_allclose(area, h * h, rtol=1e-12)                 # counter-clockwise, h^2
    np.testing.assert_allclose(np.ptp(x, axis=1), h, rtol=1e-12)
    i = np.rint((x.mean(axis=1) - ds["x"].values[0]) / h).astype(int)
    j = np.rint((y.mean(axis=1) - ds["y"].values[0]) / h).astype(int)
    np.testing.assert_allclose(x.mean(axis=1), ds["x"].values[i], atol=1e-12)
    np.testing.assert_allclose(y.mean(axis=1), ds["y"].values[j], atol=1e-12)
    return j, i


def assert_holds(path, ds):
    """The file at ``path`` holds ``ds``'s medium cells and every grid field exactly."""
    mesh = meshio.read(path)
    j, i = cell_values(mesh, ds)
    mask = ds["mask"].values
    assert len(j) == mask.sum() and np.all(mask[j, i] == 1)
    assert len(set(zip(j, i))) == len(j)                                # each cell once
    assert len(np.unique(mesh.points, axis=0)) == len(mesh.points)      # shared corners merged
    assert sorted(mesh.cell_data) == sorted(grid_fields(ds) + ["velocity"])    # (vx, vy, 0)
    for name in grid_fields(ds):
        (values,) = mesh.cell_data[name]
        assert values.dtype == np.float64
        np.testing.assert_array_equal(values, ds[name].values[j, i], err_msg=name)


@pytest.mark.parametrize("name", ["channel", "paper"])
def test_vtu_holds_the_medium_cells_and_every_field_exactly(steady, name, tmp_path):
    ds = steady[name]
    path = fm.to_vtk(ds, tmp_path / f"{name}.vtu")
    assert path == tmp_path / f"{name}.vtu"
    assert_holds(path, ds)
    # a grid of n x n cells has (n + 1)^2 corners; the funnel drops those of no medium cell
    points = len(meshio.read(path).points)
    assert points == 121 if name == "channel" else points < 121


def test_transient_is_a_series_named_in_a_pvd(startup, tmp_path):
    pvd = fm.to_vtk(startup, tmp_path / "startup.vtu")
    assert pvd == tmp_path / "startup.pvd" and not (tmp_path / "startup.vtu").exists()
    root = ET.parse(pvd).getroot()
    assert root.get("type") == "Collection"
    entries = root.find("Collection").findall("DataSet")
    assert [float(e.get("timestep")) for e in entries] == list(startup["time"].values)
    assert [e.get("file") for e in entries] == [f"startup_{k:04d}.vtu" for k in range(3)]
    for k, entry in enumerate(entries):
        assert_holds(tmp_path / entry.get("file"), startup.isel(time=k))
    one = fm.to_vtk(startup, tmp_path / "late.vtu", time=0.021)         # nearest: 0.02
    assert_holds(one, startup.sel(time=0.02))


def test_a_study_needs_one_case(study, tmp_path):
    with pytest.raises(fm.ParameterError, match=r"holds 2 cases \(eta0 = 1, 2\); choose one "
                                                r"with sel="):
        fm.to_vtk(study, tmp_path / "study.vtu")
    assert_holds(fm.to_vtk(study, tmp_path / "a.vtu", sel={"eta0": 2.0}), study.sel(eta0=2.0))
    assert_holds(fm.to_vtk(study.sel(eta0=1.0), tmp_path / "b.vtu"), study.sel(eta0=1.0))
    with pytest.raises(fm.ParameterError, match=r"eta0=3.0 is not a value of eta0; allowed: 1, 2"):
        fm.to_vtk(study, tmp_path / "c.vtu", sel={"eta0": 3.0})
    with pytest.raises(fm.ParameterError, match=r"path='.*c.vtk' must end in .vtu"):
        fm.to_vtk(study, tmp_path / "c.vtk", sel={"eta0": 1.0})
    assert not list(tmp_path.glob("c.*"))


def test_cli_export(study, startup, tmp_path, capsys):
    study.to_netcdf(tmp_path / "study.nc")
    startup.to_netcdf(tmp_path / "startup.nc")
    out = tmp_path / "case.vtu"
    assert main(["export", str(tmp_path / "study.nc"), "--vtk", str(out), "--sel", "eta0=2"]) == 0
    assert f"written {out}" in capsys.readouterr().out
    assert_holds(out, study.sel(eta0=2.0))
    assert main(["export", str(tmp_path / "study.nc"), "--vtk", str(out)]) == 2
    assert "2 cases (eta0 = 1, 2)" in capsys.readouterr().err
    assert main(["export", str(tmp_path / "study.nc"), "--vtk", str(out), "--sel", "lam=1"]) == 2
    assert "'lam' is not a case dimension of this result; its cases: eta0 = 1, 2" in \
        capsys.readouterr().err
    assert main(["export", str(tmp_path / "startup.nc"), "--vtk", str(tmp_path / "s.vtu")]) == 0
    assert "s.pvd (a collection of 3 .vtu files beside it)" in capsys.readouterr().out
    assert len(list(tmp_path.glob("s_*.vtu"))) == 3
