"""Plots of result Datasets: the drawn data are the dataset's, the files are written."""

import subprocess
import sys

import matplotlib.pyplot as plt
import numpy as np
import pytest
import xarray as xr
from matplotlib.collections import LineCollection, QuadMesh
from matplotlib.colors import LogNorm, TwoSlopeNorm
from PIL import Image

import fipymodel as fm
from fipymodel import plotting
from fipymodel.cli import main

# conftest.py selects the Agg backend


@pytest.fixture(scope="module")
def paper():
    return fm.solve(fm.scene("paper", n=20))                                   # 0.7 s


@pytest.fixture(scope="module")
def startup():
    return fm.solve(fm.scene("paper-startup", n=10, dt=0.01, adaptive_dt=False, t_end=0.02,
                             snapshots=(0.01, 0.02)))                          # 0.5 s


@pytest.fixture(scope="module")
def swept():
    """Three cases along a leading ``eta0`` dimension, laid out like fm.sweep's result."""
    base = fm.scene("funnel-newtonian", n=20)
    cases = [fm.solve(base.replace(eta0=e)).expand_dims(eta0=[e]) for e in (0.5, 1.0, 2.0)]
    ds = xr.concat(cases, dim="eta0", combine_attrs="drop_conflicts")
    ds["mask"] = ds["mask"].isel(eta0=0, drop=True)
    return ds


@pytest.fixture(autouse=True)
def close_figures():
    yield
    plt.close("all")


def quadmesh(ax):
    return next(c for c in ax.collections if isinstance(c, QuadMesh))


def drawn(ax, ds):
    """The drawn (y, x) values, NaN where nothing is drawn."""
    values = np.ma.asarray(quadmesh(ax).get_array()).reshape(ds.sizes["y"], ds.sizes["x"])
    return values.filled(np.nan)


def grid_walls(ax):
    return next(c for c in ax.collections
                if isinstance(c, LineCollection) and c.get_label() == "grid walls")


def nearest_lower(values, value):
    """The documented rule: nearest cell centre, the lower one on a tie."""
    d = np.abs(values - value)
    return int(np.flatnonzero(d <= d.min() + 1e-12)[0])


# -- maps ------------------------------------------------------------------------

def test_field_map_draws_the_dataset_values(paper, tmp_path):
    ax = plotting.field_map(paper, "J")
    drawn = np.ma.asarray(quadmesh(ax).get_array()).reshape(paper.sizes["y"], paper.sizes["x"])
    inside = paper["mask"].values == 1
    assert np.all(np.isfinite(drawn[inside])) and not np.ma.is_masked(drawn[inside])
    np.testing.assert_array_equal(drawn[inside], paper["J"].values[inside])
    assert np.all(np.ma.getmaskarray(drawn)[~inside])
    assert ax.figure.axes[-1].get_ylabel() == "microinertia [1]"          # the colorbar
    assert "paper" in ax.get_title() and "n = 20" in ax.get_title()
    path = plotting.save(ax.figure, tmp_path / "deep" / "dir" / "J.png")
    assert path.is_file() and path.stat().st_size > 1000


def test_walls_separate_medium_from_outside_and_outline_is_the_funnel(paper):
    ax = plotting.field_map(paper, "p")
    mask = np.pad(paper["mask"].values == 1, 1)
    x, y, h = paper["x"].values, paper["y"].values, paper.attrs["h"]

    def inside(px, py):
        i = int(np.floor((px - (x[0] - h / 2)) / h)) + 1
        j = int(np.floor((py - (y[0] - h / 2)) / h)) + 1
        return mask[j, i]

    segments = grid_walls(ax).get_segments()
    assert len(segments) > 0
    for (x0, y0), (x1, y1) in segments:
        mx, my = (x0 + x1) / 2, (y0 + y1) / 2
        nx, ny = (y1 - y0) / h, (x0 - x1) / h                 # unit normal of the face
        assert inside(mx + nx * h / 2, my + ny * h / 2) != inside(mx - nx * h / 2, my - ny * h / 2)
    # every boundary face is drawn once: count faces between True and False in the padded mask
    faces = np.count_nonzero(mask[:, 1:] != mask[:, :-1]) + np.count_nonzero(mask[1:] != mask[:-1])
    assert len(segments) == faces
    outline = next(line for line in ax.lines if line.get_label() == "geometry")
    vertices = set(zip(np.round(outline.get_xdata(), 12), np.round(outline.get_ydata(), 12)))
    assert {(-0.2, 0.0), (0.2, 0.0), (0.5, 0.3), (0.5, 1.0), (-0.5, 1.0), (-0.5, 0.3)} == vertices


def hourglass(x, y):
    return np.abs(x) < 0.2 + 0.6 * np.abs(y - 0.5)


def test_user_mask_has_walls_but_no_outline():
    ds = fm.solve(fm.scene("funnel-newtonian", n=20, mask=hourglass))
    ax = plotting.field_map(ds, "speed", streamlines=True)
    assert len(grid_walls(ax).get_segments()) > 0
    assert not [line for line in ax.lines if line.get_label() == "geometry"]


def test_derived_fields_and_log_colours(paper):
    inside = paper["mask"].values == 1
    ax = plotting.field_map(paper, "speed")
    drawn = np.ma.asarray(quadmesh(ax).get_array()).reshape(inside.shape)
    np.testing.assert_allclose(drawn[inside], np.hypot(paper.vx, paper.vy).values[inside])
    ax = plotting.field_map(paper, "|vy|", log=True)
    mesh = quadmesh(ax)
    assert isinstance(mesh.norm, LogNorm)
    drawn = np.ma.asarray(mesh.get_array()).reshape(inside.shape)
    np.testing.assert_allclose(drawn[inside], np.abs(paper.vy.values[inside]))


def test_streamlines_stay_in_the_medium(paper):
    ax = plotting.field_map(paper, "speed", streamlines=True)
    lines = [c for c in ax.collections if isinstance(c, LineCollection) and c is not grid_walls(ax)]
    points = np.concatenate([np.asarray(s) for c in lines for s in c.get_segments()])
    assert len(points) > 100
    h, x0 = paper.attrs["h"], paper["x"].values[0] - paper.attrs["h"] / 2
    i = np.clip(((points[:, 0] - x0) / h).astype(int), 0, paper.sizes["x"] - 1)
    j = np.clip((points[:, 1] / h).astype(int), 0, paper.sizes["y"] - 1)
    assert np.all(paper["mask"].values[j, i] == 1)


def test_transient_map_picks_the_snapshot(startup):
    ax = plotting.field_map(startup, "J")                                   # default: last
    inside = startup["mask"].values == 1
    drawn = np.ma.asarray(quadmesh(ax).get_array()).reshape(inside.shape)
    np.testing.assert_array_equal(drawn[inside], startup["J"].isel(time=-1).values[inside])
    assert "t = 0.02" in ax.get_title()
    ax = plotting.field_map(startup, "J", time=0.011)                       # nearest: 0.01
    drawn = np.ma.asarray(quadmesh(ax).get_array()).reshape(inside.shape)
    np.testing.assert_array_equal(drawn[inside], startup["J"].sel(time=0.01).values[inside])


def test_map_errors_name_the_problem(paper, swept):
    with pytest.raises(fm.ParameterError, match=r"field 'nope' is not in this dataset; "
                                                r"available: vx, vy, p, J, eta, half_vorticity, speed"):
        plotting.field_map(paper, "nope")
    with pytest.raises(fm.ParameterError, match=r"isel\(eta0=0\)"):
        plotting.field_map(swept, "p")
    with pytest.raises(fm.ParameterError, match="no time dimension"):
        plotting.field_map(paper, "p", time=1.0)


# -- colours ---------------------------------------------------------------------

def test_signed_fields_are_centred_at_zero(paper):
    ax = plotting.field_map(paper, "vx")
    mesh, vx = quadmesh(ax), paper["vx"].values
    assert isinstance(mesh.norm, TwoSlopeNorm) and mesh.norm.vcenter == 0.0
    assert mesh.norm(0.0) == 0.5 and mesh.cmap.name == "RdBu_r"
    assert mesh.norm.vmin == -mesh.norm.vmax == -np.nanmax(np.abs(vx))
    # p of one sign (here > 0) is drawn on a sequential map over its range
    mesh, p = quadmesh(plotting.field_map(paper, "p")), paper["p"].values
    assert np.nanmin(p) > 0 and mesh.cmap.name == "viridis"
    assert (mesh.norm.vmin, mesh.norm.vmax) == (np.nanmin(p), np.nanmax(p))
    # any field taking both signs is centred too; a one-signed one keeps its range
    # (J, eta, speed, Phi are of one sign by definition: a sequential map whatever round-off does)
    shifted = paper.assign(vy=paper["vy"] - float(paper["vy"].mean()))
    assert quadmesh(plotting.field_map(shifted, "vy")).norm(0.0) == 0.5
    shifted = paper.assign(J=paper["J"] - float(paper["J"].mean()))
    assert quadmesh(plotting.field_map(shifted, "J")).cmap.name == "viridis"
    mesh = quadmesh(plotting.field_map(paper, "J"))
    assert mesh.cmap.name == "viridis" and not isinstance(mesh.norm, TwoSlopeNorm)
    assert (mesh.norm.vmin, mesh.norm.vmax) == (np.nanmin(paper["J"]), np.nanmax(paper["J"]))


def test_vmin_vmax_cmap_and_colorbar_are_honoured(paper):
    ax = plotting.field_map(paper, "J", vmin=2.0, vmax=5.0, cmap="magma")
    mesh = quadmesh(ax)
    assert (mesh.norm.vmin, mesh.norm.vmax, mesh.cmap.name) == (2.0, 5.0, "magma")
    assert len(ax.figure.axes) == 2                                     # the map and its colorbar
    ax = plotting.field_map(paper, "p", vmin=-0.01, vmax=0.03, colorbar=False)
    mesh = quadmesh(ax)
    assert (mesh.norm.vmin, mesh.norm.vmax, mesh.norm(0.0)) == (-0.01, 0.03, 0.5)
    assert ax.figure.axes == [ax]
    assert quadmesh(plotting.field_map(paper, "vx", vmax=0.02)).norm.vmin == -0.02  # mirrored
    # a map given by name draws over the data's range, uncentred
    mesh = quadmesh(plotting.field_map(paper, "p", cmap="inferno"))
    assert (mesh.norm.vmin, mesh.norm.vmax) == (np.nanmin(paper["p"]), np.nanmax(paper["p"]))
    with pytest.raises(fm.ParameterError, match=r"cmap='nope' is not a matplotlib colour map; "
                                                r"allowed: .*viridis"):
        plotting.field_map(paper, "p", cmap="nope")
    with pytest.raises(fm.ParameterError, match=r"vmin=3.0 must be below vmax=2.0"):
        plotting.field_map(paper, "J", vmin=3.0, vmax=2.0)


def test_labels_carry_units_and_the_aspect_is_equal(paper):
    ax = plotting.field_map(paper, "half_vorticity")
    assert (ax.get_xlabel(), ax.get_ylabel(), ax.get_aspect()) == ("x", "y", 1.0)  # units 1
    label = ax.figure.axes[-1].get_ylabel()
    assert label.endswith("[1]") and max(len(line) for line in label.splitlines()) <= 40


# -- selection -------------------------------------------------------------------

def test_select_case_by_value(swept, startup):
    pick = fm.select_case(swept, {"eta0": 0.9})                        # nearest: 1.0
    xr.testing.assert_identical(pick, swept.isel(eta0=1))
    assert fm.select_case(swept, {"eta0": "2"})["eta0"].item() == 2.0  # text, as from --sel
    along = swept.assign_coords(g=("eta0", [1.0, 2.0, 3.0]))           # a zipped parameter
    assert fm.select_case(along, {"g": 3.0})["eta0"].item() == 2.0
    with pytest.raises(fm.ParameterError, match="choose different cases along 'eta0'"):
        fm.select_case(along, {"g": 3.0, "eta0": 0.5})
    with pytest.raises(fm.ParameterError, match=r"eta0=7.0 is not a value of eta0; "
                                                r"allowed: 0.5, 1, 2"):
        fm.select_case(swept, {"eta0": 7.0})
    with pytest.raises(fm.ParameterError, match=r"'lam' is not a case dimension of this result; "
                                                r"its cases: eta0 = 0.5, 1, 2 \(g = 1, 2, 3\)"):
        fm.select_case(along, {"lam": 0.2})
    with pytest.raises(fm.ParameterError, match=r"holds 3 cases \(eta0 = 0.5, 1, 2\)"):
        fm.select_case(swept)
    failed = swept.assign(error=("eta0", ["", "diverged: NaN in p", ""]))
    with pytest.raises(fm.ParameterError, match=r"the case eta0=1.0 failed in its study: "
                                                r"diverged: NaN in p"):
        fm.select_case(failed, {"eta0": 1.0})
    late = fm.select_case(startup, time=0.013)                           # nearest: 0.01
    assert late["time"].item() == 0.01 and "time" not in late.dims
    with pytest.raises(fm.ParameterError, match=r"time=5.0 is not a value of time; "
                                                r"allowed: 0.01, 0.02"):
        fm.select_case(startup, time=5.0)


# -- sections --------------------------------------------------------------------

@pytest.mark.parametrize("y", [0.5, 0.33, 0.1])
def test_horizontal_section_is_the_nearest_row_right_half(paper, y):
    ax = plotting.section(paper, "p", y=y)
    line = ax.lines[-1]
    j = nearest_lower(paper["y"].values, y)
    row = paper["p"].isel(y=j)
    keep = (row["x"].values >= 0) & np.isfinite(row.values)
    np.testing.assert_array_equal(line.get_xdata(), row["x"].values[keep])
    np.testing.assert_array_equal(line.get_ydata(), row.values[keep])
    assert np.all(np.isfinite(line.get_ydata()))
    assert line.get_label() == f"y = {paper['y'].values[j]:.3g}"
    full = plotting.section_data(paper, "p", y=y, right_half=False)
    assert full.sizes["x"] == np.count_nonzero(np.isfinite(row.values))


def test_vertical_section_and_argument_check(paper):
    ax = plotting.section(paper, "J", x=0.12, label="centre-ish", color="C2")
    line = ax.lines[-1]
    column = paper["J"].sel(x=0.125)
    np.testing.assert_array_equal(line.get_ydata(), column.dropna("y").values)
    assert line.get_label() == "centre-ish" and ax.get_xlabel() == "y"
    with pytest.raises(fm.ParameterError, match="exactly one of y="):
        plotting.section(paper, "J")
    with pytest.raises(fm.ParameterError, match="exactly one of y="):
        plotting.section(paper, "J", x=0.0, y=0.5)


def test_sweep_sections_one_line_per_value(swept):
    ax = plotting.sweep_sections(swept, "vy", "eta0", y=0.5)
    assert [t.get_text() for t in ax.get_legend().get_texts()] == \
        ["eta0 = 0.5", "eta0 = 1", "eta0 = 2"]
    j = nearest_lower(swept["y"].values, 0.5)
    for k, line in enumerate(ax.lines):
        row = swept["vy"].isel(eta0=k, y=j)
        keep = (row["x"].values >= 0) & np.isfinite(row.values)
        np.testing.assert_array_equal(line.get_ydata(), row.values[keep])
    with pytest.raises(fm.ParameterError, match="'lam' is not swept in this dataset; swept: eta0"):
        plotting.sweep_sections(swept, "vy", "lam", y=0.5)


def test_draw_sections_at_the_section_rows(paper):
    ax = plotting.draw_sections(paper, ys=(0.1, 0.5), xs=(0.0,))
    drawn = [line for line in ax.lines if line.get_label() != "geometry"]
    rows = [line for line in drawn if np.ptp(line.get_ydata()) == 0]
    columns = [line for line in drawn if np.ptp(line.get_xdata()) == 0]
    y = paper["y"].values
    assert [line.get_ydata()[0] for line in rows] == [y[nearest_lower(y, 0.1)],
                                                      y[nearest_lower(y, 0.5)]]
    assert columns[0].get_xdata()[0] == paper["x"].values[nearest_lower(paper["x"].values, 0.0)]
    # the row near the outlet spans just the medium's cells
    j = nearest_lower(y, 0.1)
    cells = paper["x"].values[paper["mask"].values[j] == 1]
    h = paper.attrs["h"]
    np.testing.assert_allclose(rows[0].get_xdata(), [cells[0] - h / 2, cells[-1] + h / 2])


# -- files and the command line --------------------------------------------------

def test_plot_file_picks_last_snapshot_and_needs_a_case(startup, swept, tmp_path, monkeypatch):
    titles = []
    real_save = plotting.save
    monkeypatch.setattr(plotting, "save",
                        lambda fig, path: (titles.append(fig.axes[0].get_title()),
                                           real_save(fig, path))[1])
    startup.to_netcdf(tmp_path / "startup.nc")
    swept.to_netcdf(tmp_path / "swept.nc")
    out = plotting.plot_file(tmp_path / "startup.nc")
    assert out == tmp_path / "startup.png" and out.is_file()
    assert "t = 0.02" in titles[-1] and "last of 2 snapshots" in titles[-1]
    # a study is refused without a case (as export refuses it), drawn with one
    with pytest.raises(fm.ParameterError, match=r"holds 3 cases \(eta0 = 0.5, 1, 2\)"):
        plotting.plot_file(tmp_path / "swept.nc", out=tmp_path / "png" / "swept.png")
    out = plotting.plot_file(tmp_path / "swept.nc", field="speed", streamlines=True,
                             out=tmp_path / "png" / "swept.png", sel={"eta0": 0.5})
    assert out.is_file() and "eta0 = 0.5" in titles[-1] and "first of" not in titles[-1]
    with pytest.raises(fm.ParameterError, match="does not exist"):
        plotting.plot_file(tmp_path / "missing.nc")


def test_cli_plot(tmp_path, capsys):
    nc = tmp_path / "paper.nc"
    run = [sys.executable, "-m", "fipymodel.cli"]
    subprocess.run(run + ["run", "paper", "--n", "20", "--out", str(nc), "--quiet"],
                   check=True, capture_output=True, text=True)
    png = tmp_path / "p.png"
    done = subprocess.run(run + ["plot", str(nc), "--field", "p", "--out", str(png),
                                 "--streamlines"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert png.is_file() and png.stat().st_size > 1000 and str(png) in done.stdout
    # in-process (faster): the default field and output name, and the error for a bad field
    assert main(["plot", str(nc)]) == 0 and (tmp_path / "paper.png").is_file()
    assert main(["plot", str(nc), "--field", "pressure"]) == 2
    err = capsys.readouterr().err
    assert "field 'pressure' is not in this dataset" in err and "available: vx, vy, p, J" in err


def figures_saved_by(monkeypatch) -> list:
    """The figures plotting.save is given from now on (the files are still written)."""
    figures, real_save = [], plotting.save
    monkeypatch.setattr(plotting, "save",
                        lambda fig, path: (figures.append(fig), real_save(fig, path))[1])
    return figures


def test_cli_plot_selects_case_time_and_cmap(swept, startup, tmp_path, monkeypatch, capsys):
    swept.to_netcdf(tmp_path / "swept.nc")
    startup.to_netcdf(tmp_path / "startup.nc")
    figures = figures_saved_by(monkeypatch)
    assert main(["plot", str(tmp_path / "swept.nc"), "--field", "p", "--sel", "eta0=0.9",
                 "--cmap", "PuOr", "--out", str(tmp_path / "a.png")]) == 0
    ax = figures[-1].axes[0]
    np.testing.assert_array_equal(drawn(ax, swept), swept["p"].sel(eta0=1.0).values)
    assert quadmesh(ax).cmap.name == "PuOr" and "eta0 = 1" in ax.get_title()
    assert main(["plot", str(tmp_path / "startup.nc"), "--field", "J", "--time", "0.011",
                 "--out", str(tmp_path / "b.png")]) == 0
    ax = figures[-1].axes[0]
    np.testing.assert_array_equal(drawn(ax, startup), startup["J"].sel(time=0.01).values)
    assert "t = 0.01" in ax.get_title() and "snapshots" not in ax.get_title()
    capsys.readouterr()
    for argv, words in [(["--sel", "eta0=7"], "eta0=7.0 is not a value of eta0; "
                                              "allowed: 0.5, 1, 2"),
                        (["--sel", "lam=0.2"], "'lam' is not a case dimension of this result; "
                                               "its cases: eta0 = 0.5, 1, 2"),
                        (["--sel", "eta0"], "--sel 'eta0' must look like NAME=VALUE"),
                        (["--sel", "eta0=1", "--time", "1"], "no time dimension (a steady "
                                                             "result)"),
                        ([], "holds 3 cases (eta0 = 0.5, 1, 2); choose one")]:
        assert main(["plot", str(tmp_path / "swept.nc"), "--out", str(tmp_path / "c.png"),
                     *argv]) == 2
        assert words in capsys.readouterr().err
    assert not (tmp_path / "c.png").exists()


# -- animation -------------------------------------------------------------------

def test_animation_one_frame_per_snapshot_on_one_colour_range(startup, tmp_path, monkeypatch):
    frames, real_map = [], plotting.field_map

    def recording_map(*args, **kwargs):
        ax = real_map(*args, **kwargs)
        frames.append((quadmesh(ax).norm.vmin, quadmesh(ax).norm.vmax, ax.get_title(),
                       drawn(ax, startup)))
        return ax

    monkeypatch.setattr(plotting, "field_map", recording_map)
    out = plotting.animate(startup, "p", tmp_path / "p.gif")
    assert out == tmp_path / "p.gif"
    with Image.open(out) as gif:
        assert gif.n_frames == startup.sizes["time"] == 2
    p = startup["p"].values                          # one range over all frames; p > 0 here,
    assert np.nanmin(p) > 0                          # so a sequential map over its range
    for (vmin, vmax, title, values), t in zip(frames, startup["time"].values):
        assert (vmin, vmax) == (np.nanmin(p), np.nanmax(p)) and f"t = {t:.4g}" in title
        np.testing.assert_array_equal(values, startup["p"].sel(time=t).values)
    with pytest.raises(fm.ParameterError, match="animate needs a transient result"):
        plotting.animate(startup.isel(time=0), "vy", tmp_path / "steady.gif")
    with pytest.raises(fm.ParameterError, match="give a file name ending in .gif"):
        plotting.animate(startup, "vy", tmp_path / "vy.mp4")


def test_cli_animate(startup, tmp_path, capsys):
    startup.to_netcdf(tmp_path / "startup.nc")
    assert main(["animate", str(tmp_path / "startup.nc"), "--field", "J"]) == 0
    gif = tmp_path / "startup.gif"
    assert f"written {gif} (2 frames)" in capsys.readouterr().out
    with Image.open(gif) as image:
        assert image.n_frames == 2
