"""Reproduce every results figure of the paper (Figs. 3-14) from study datasets.

Fomicheva, Vilchevskaya, Bessonov, Mueller, *Continuum Mech. Thermodyn.* 33
(2021) 1347-1362, section 3.  Four datasets, saved as netCDF in the output
directory, feed twelve figures::

    steady.nc      fm.solve(fm.scene("paper", n=n))                      Figs. 5-11
    constant.nc    the same scene with viscosity="constant" (eta = eta0)  Figs. 12-13
    lam.nc         fm.sweep(... lam=[0.05, 0.1, 0.125, 0.15, 0.2])         Fig. 14
    transient.nc   fm.solve(fm.scene("paper-startup", n=transient_n))     Figs. 3-4
                   (the paper's four times, and t = 120 for statement 8's late pair)

The viscosity law, eta0 and eta_star are the scenes' defaults (not fixed
here); every figure's title says which were used.  Sections are those of the
paper: horizontal rows at y = 0.99, 0.8, 0.6, 0.4, 0.2, 0.01 on the right
half x >= 0, vertical columns at x = 0, 0.1, 0.2, 0.3, 0.4 (x = 0 is the axis;
a value on a cell edge takes the row below / the column to the left, see
:func:`fipymodel.output.plotting.section_data`).

Besides ``figNN_*.png`` the script writes, for every section figure, the
plotted curves as ``figNN_*.csv`` (long format: one row per plotted point)
and ``figures.json`` (figure number -> file, caption, data), and prints
``RESULT name=value ...`` lines with key numbers.

Usage::

    python studies/reproduce_paper.py                 # n = 200 (the paper's grid)
    python studies/reproduce_paper.py --quick         # n = 30, transient n = 20
    python studies/reproduce_paper.py --reuse         # load matching datasets from --out-dir
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
from matplotlib.figure import Figure  # noqa: E402

import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402

import fipymodel as fm  # noqa: E402
from fipymodel import plotting  # noqa: E402

LAMS = (0.05, 0.1, 0.125, 0.15, 0.2)
PAPER_TIMES = (0.00105, 0.0525, 0.105, 105.0)      # the snapshots of the paper's Figs. 3-4
HORIZONTAL = (0.99, 0.8, 0.6, 0.4, 0.2, 0.01)      # y of the horizontal sections
VERTICAL = (0.0, 0.1, 0.2, 0.3, 0.4)               # x of the vertical sections (x = 0: axis)
CMAP = "turbo_r"   # red = small, violet = large, as the paper's colour plots
DEFAULT_OUT = Path("studies/output/paper")

#: what each figure shows, filled by the figure functions: number -> file, caption, data
FIGURES: dict[int, dict] = {}

#: scene parameters that must agree for a saved dataset to be reused
REUSE_KEYS = ("name", "n", "viscosity", "eta0", "eta_star", "lam", "g", "alpha", "J0", "p0",
              "grinding", "inertia", "scheme", "transient", "L0", "H1", "tolerance")


# -- datasets --------------------------------------------------------------------

def _scenes(n: int, transient_n: int) -> dict:
    base = fm.scene("paper", n=n)
    return {"steady": base, "constant": base.replace(viscosity="constant"),
            "lam": base, "transient": fm.scene("paper-startup", n=transient_n)}


def _same(a, b) -> bool:
    if isinstance(b, bool):
        b = int(b)
    if isinstance(b, (tuple, list)):
        return np.array_equal(np.atleast_1d(np.asarray(a, dtype=float)), np.asarray(b, float))
    if isinstance(b, (int, float)) and not isinstance(a, str):
        return bool(np.isclose(float(a), float(b), rtol=1e-12, atol=0))
    return str(a) == str(b)


def _reusable(path: Path, scene, lams=None) -> xr.Dataset | None:
    """The dataset saved at ``path`` if it was computed from ``scene`` (and ``lams``)."""
    if not path.is_file():
        return None
    with xr.open_dataset(path) as opened:
        ds = opened.load()
    params = scene.parameters()
    keys = list(REUSE_KEYS) + (["snapshots"] if scene.transient else [])
    for key in keys:
        if lams is not None and key == "lam":
            continue
        if key not in ds.attrs or not _same(ds.attrs[key], params[key]):
            print(f"  {path.name}: not reused ({key} = {ds.attrs.get(key)!r}, "
                  f"wanted {params[key]!r})")
            return None
    if lams is not None and ("lam" not in ds.dims
                             or not np.allclose(ds["lam"].values, lams)):
        print(f"  {path.name}: not reused (other lam values)")
        return None
    return ds


def compute_datasets(n: int, transient_n: int, out_dir, workers: int = 1,
                     reuse: bool = False) -> dict[str, xr.Dataset]:
    """Solve (or, with ``reuse``, load) the four datasets and save them in ``out_dir``.

    Returns ``{"steady", "constant", "lam", "transient"}`` -> Dataset.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    scenes = _scenes(n, transient_n)
    datasets = {}
    for key, scene in scenes.items():
        path = out_dir / f"{key}.nc"
        lams = LAMS if key == "lam" else None
        ds = _reusable(path, scene, lams) if reuse else None
        how = "reused"
        t0 = time.perf_counter()
        if ds is None:
            how = "computed"
            if key == "lam":
                ds = fm.sweep(scene, lam=list(LAMS), workers=workers, progress=True,
                              store=out_dir / "lam.cases")
                how += f", {ds.attrs['cases_run']} cases run, {ds.attrs['cases_reused']} " \
                       "reused from lam.cases"
            else:
                ds = fm.solve(scene)
            ds.to_netcdf(path)
        wall = ds.attrs.get("study_wall_time_s", ds.attrs.get("wall_time_s", np.nan))
        print(f"dataset {path.name}: scene {scene.name}, n = {scene.n}, "
              f"{_reason(ds)}, wall time {float(wall):.2f} s ({how}; this step "
              f"{time.perf_counter() - t0:.2f} s)", flush=True)
        datasets[key] = ds
    return datasets


def _reason(ds: xr.Dataset) -> str:
    if "converged" in ds.data_vars:          # a sweep: one flag per case
        return f"{int(np.nansum(ds['converged'].values))}/{ds['converged'].size} converged"
    if "reason" in ds.data_vars:             # a transient: one reason per snapshot
        done = int(np.sum(ds["snapshot_reason"].values == "converged"))
        return f"{ds.attrs.get('reason', '?')} ({done}/{ds['reason'].size} snapshots converged)"
    return str(ds.attrs.get("reason", "?"))


# -- helpers ---------------------------------------------------------------------

def _scene_line(ds: xr.Dataset, lam=None) -> str:
    """The scene's name, viscosity law, eta0, eta_star, lam and n, for titles."""
    a = ds.attrs
    if lam is None:
        lam = ", ".join(f"{v:g}" for v in ds["lam"].values) if "lam" in ds.dims else \
            f"{float(a['lam']):g}"
    law = str(a["viscosity"])
    law_text = (f"eta = eta0 = {float(a['eta0']):g}" if law == "constant"
                else f"viscosity {law}, eta0 = {float(a['eta0']):g}, "
                     f"eta_star = {float(a['eta_star']):g}, lam = {lam}")
    return f"scene {a['name']}: {law_text}, n = {int(a['n'])}"


def _coord_label(ds: xr.Dataset, dim: str) -> str:
    attrs = ds[dim].attrs
    return f"{attrs.get('long_name', dim)} {dim} [{attrs.get('units', '1')}]"


def _outlet_mean_J(ds: xr.Dataset) -> xr.DataArray:
    """Mean J over the bottom row of medium cells (the outlet), per case."""
    return ds["J"].isel(y=0).mean("x")


def _outlet_centre_J(ds: xr.Dataset) -> float:
    return float(plotting.section_data(ds, "J", y=0.0).isel(x=0))


def _argmax_xy(da: xr.DataArray) -> tuple[float, float]:
    j, i = np.unravel_index(int(np.nanargmax(da.values)), da.shape)
    return float(da["x"][i]), float(da["y"][j])


class Curves:
    """Records every plotted section curve (what is on the axes) for the CSV."""

    def __init__(self):
        self.rows = []

    def record(self, ax, panel: str, dataset: str, field: str, along: str, requested: float,
               case: str = "", case_value: float = np.nan):
        line = ax.lines[-1]
        coords, values = (np.asarray(v, dtype=float) for v in line.get_data())
        for c, v in zip(coords, values):
            self.rows.append({"panel": panel, "dataset": dataset, "field": field,
                              "section": "y" if along == "x" else "x",
                              "requested": requested, "label": line.get_label(),
                              "case": case, "case_value": case_value, "along": along,
                              "coordinate": c, "value": v})

    def write(self, path: Path) -> Path:
        with open(path, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(self.rows[0]))
            writer.writeheader()
            writer.writerows(self.rows)
        return path


def _draw(curves: Curves, ax, ds, field, panel, dataset, *, y=None, x=None, label=None, **kw):
    """One section (plotting.section) and its record."""
    plotting.section(ds, field, y=y, x=x, ax=ax, label=label, **kw)
    along = "x" if y is not None else "y"
    curves.record(ax, panel, dataset, field, along, y if y is not None else x)


def _legend(ax, ncol=3):
    """Legend below the axes, so that it never covers the curves."""
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=ncol, fontsize=8,
              frameon=False)


def _finish(fig, number: int, stem: str, caption: str, out_dir, curves: Curves | None = None
            ) -> Path:
    out_dir = Path(out_dir)
    path = plotting.save(fig, out_dir / f"fig{number:02d}_{stem}.png")
    entry = {"file": path.name, "caption": caption}
    if curves is not None and curves.rows:
        entry["data"] = curves.write(out_dir / f"fig{number:02d}_{stem}.csv").name
    FIGURES[number] = entry
    return path


def _two_section_panels(ds: xr.Dataset, field: str, title: str, number: int, stem: str,
                        caption: str, out_dir, ys=HORIZONTAL, xs=VERTICAL) -> Path:
    """Left: ``field`` vs x at each y (x >= 0); right: vs y at each x."""
    fig = Figure(figsize=(12, 5.2), layout="constrained")
    left, right = fig.subplots(1, 2)
    curves = Curves()
    for y in ys:
        _draw(curves, left, ds, field, "left", "steady", y=y)
    for x in xs:
        _draw(curves, right, ds, field, "right", "steady", x=x)
    left.set_title("horizontal sections (x >= 0)")
    right.set_title("vertical sections")
    for ax, dim in ((left, "x"), (right, "y")):
        ax.set_xlabel(_coord_label(ds, dim))
        ax.grid(alpha=0.3)
        _legend(ax)
    fig.suptitle(f"Fig. {number}: {title}\n{_scene_line(ds)}")
    return _finish(fig, number, stem, caption, out_dir, curves)


# -- Figs. 3-5: maps -------------------------------------------------------------

def paper_snapshots(transient: xr.Dataset) -> xr.Dataset:
    """The snapshots at the paper's times (``PAPER_TIMES``), else the first four."""
    t = transient["time"].values
    keep = [k for k in range(t.size) if np.isclose(t[k], PAPER_TIMES, rtol=1e-9, atol=0).any()]
    return transient.isel(time=keep if len(keep) == len(PAPER_TIMES) else slice(0, 4))


def _time_maps(transient: xr.Dataset, field: str, number: int, stem: str, what: str,
               paper: str, out_dir) -> Path:
    transient = paper_snapshots(transient)
    fig = Figure(figsize=(11, 9.5), layout="constrained")
    axes = fig.subplots(2, 2).ravel()
    maxima = []
    for ax, t in zip(axes, transient["time"].values):
        plotting.field_map(transient, field, ax=ax, time=float(t), cmap=CMAP)
        maxima.append(float(plotting.field_array(transient, field).sel(time=t).max()))
    times = ", ".join(f"{t:g}" for t in transient["time"].values)
    fig.suptitle(f"Fig. {number}: {what} at t = {times}\n{_scene_line(transient)}")
    growth = ", ".join(f"{m:.3g}" for m in maxima)
    caption = (f"{what} at t = {times} (transient from the empty crusher, "
               f"n = {int(transient.attrs['n'])}); max {field} = {growth}. Paper: {paper}")
    return _finish(fig, number, stem, caption, out_dir)


def fig03_abs_vx_maps(transient: xr.Dataset, out_dir=DEFAULT_OUT) -> Path:
    """Fig. 3: |vx| at the paper's four times (2x2)."""
    return _time_maps(transient, "|vx|", 3, "abs_vx_maps", "|vx|",
                      "vx appears first in the funnel region and spreads with time; "
                      "near zero in the upper channel (Poiseuille-like flow).", out_dir)


def fig04_abs_vy_maps(transient: xr.Dataset, out_dir=DEFAULT_OUT) -> Path:
    """Fig. 4: |vy| at the paper's four times (2x2)."""
    return _time_maps(transient, "|vy|", 4, "abs_vy_maps", "|vy|",
                      "vy grows at the centre and drops near the walls; at the last time "
                      "two near-zero dead zones lie at the slanted walls.", out_dir)


def fig05_steady_p_and_J_maps(steady: xr.Dataset, out_dir=DEFAULT_OUT) -> Path:
    """Fig. 5: steady pressure (left) and microinertia (right)."""
    fig = Figure(figsize=(12, 5.2), layout="constrained")
    left, right = fig.subplots(1, 2)
    plotting.field_map(steady, "p", ax=left, cmap=CMAP)
    plotting.field_map(steady, "J", ax=right, cmap=CMAP)
    fig.suptitle(f"Fig. 5: steady pressure and microinertia\n{_scene_line(steady)}")
    xp, yp = _argmax_xy(steady["p"])
    caption = (f"Steady p (left) and J (right); max p = {float(steady['p'].max()):.3g} at "
               f"(x, y) = ({xp:.3g}, {yp:.3g}), J at the outlet centre "
               f"{_outlet_centre_J(steady):.3g}. Paper: symmetric; p highest near the "
               "slanted walls, ~0 at the outlet; J = J0 at the top, J* near the walls and "
               "in the narrowing, intermediate J at the outlet centre.")
    return _finish(fig, 5, "steady_p_and_J_maps", caption, out_dir)


# -- Fig. 6: where the sections are -----------------------------------------------

def fig06_cross_sections(steady: xr.Dataset, out_dir=DEFAULT_OUT) -> Path:
    """Fig. 6: the section lines over the geometry."""
    fig = Figure(figsize=(6.5, 6.5), layout="constrained")
    ax = fig.subplots()
    h = float(steady.attrs["h"])
    ax.axvspan(float(steady["x"].min()) - 1, -h, color="0.92", zorder=0,
               label="x < 0: not plotted (symmetry)")
    plotting.draw_sections(steady, ys=HORIZONTAL, xs=VERTICAL, ax=ax)
    for text in ax.texts:      # draw_sections puts every x label at the outlet: spread them
        if text.get_text().startswith("x ="):
            text.xy = (text.xy[0], 0.5)
            text.set_rotation(90)
            text.set_verticalalignment("center")
            text.set_bbox({"facecolor": "w", "edgecolor": "none", "pad": 1})
    ax.set_xlabel(_coord_label(steady, "x"))
    ax.set_ylabel(_coord_label(steady, "y"))
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=3, fontsize=8,
              frameon=False)
    fig.suptitle(f"Fig. 6: cross sections (red: y = const, blue: x = const)\n"
                 f"{_scene_line(steady)}", fontsize=9)
    caption = (f"Cross sections used in Figs. 7-13: rows y = {HORIZONTAL} (plotted for "
               f"x >= 0) and columns x = {VERTICAL} (x = 0 is the axis); the nearest cell "
               "row/column is used. Paper: the same sections on the right half.")
    return _finish(fig, 6, "cross_sections", caption, out_dir)


# -- Figs. 7-11: steady sections -------------------------------------------------

def fig07_pressure_sections(steady: xr.Dataset, out_dir=DEFAULT_OUT) -> Path:
    """Fig. 7: p vs x at fixed y (left), vs y at fixed x (right)."""
    row = plotting.section_data(steady, "p", y=0.8)
    spread = float((row.max() - row.min()) / abs(float(row.mean())))
    caption = (f"Pressure in horizontal (left) and vertical (right) sections; across y = 0.8 "
               f"p varies by {spread:.2g} of its mean, max p = {float(steady['p'].max()):.3g}. "
               "Paper: p constant across high sections, rising sharply toward the funnel, "
               "dropping to ~0 at the outlet.")
    return _two_section_panels(steady, "p", "pressure", 7, "pressure_sections", caption,
                               out_dir)


def fig08_J_sections(steady: xr.Dataset, out_dir=DEFAULT_OUT) -> Path:
    """Fig. 8: J vs x at fixed y (left), vs y at fixed x (right)."""
    top = plotting.section_data(steady, "J", y=0.99)
    caption = (f"Microinertia in horizontal (left) and vertical (right) sections; at y = 0.99 "
               f"J = {float(top.max()):.3g} at the axis, {float(top.min()):.3g} at the wall; "
               f"min J = {float(steady['J'].min()):.3g}. Paper: J = J0 over most of y = 0.99, "
               "J* at the walls at all heights, exponential-like decay along vertical "
               "sections, smallest in the narrowing.")
    return _two_section_panels(steady, "J", "microinertia", 8, "J_sections", caption, out_dir)


def fig09_eta_sections(steady: xr.Dataset, out_dir=DEFAULT_OUT) -> Path:
    """Fig. 9: eta vs x at fixed y (left), vs y at fixed x (right)."""
    caption = (f"Viscosity in horizontal (left) and vertical (right) sections; eta ranges "
               f"{float(steady['eta'].min()):.3g} to {float(steady['eta'].max()):.3g}. "
               "Paper: inverse of J; lowest (and constant over a stretch) at y = 0.99.")
    return _two_section_panels(steady, "eta", "viscosity", 9, "eta_sections", caption, out_dir)


def _velocity_panels(steady: xr.Dataset, number: int, stem: str, sections, dim: str,
                     caption: str, out_dir) -> Path:
    """vx (left) and |vy| (right) along ``dim`` at each of ``sections``."""
    fig = Figure(figsize=(12, 5.2), layout="constrained")
    left, right = fig.subplots(1, 2)
    curves = Curves()
    for ax, field, panel in ((left, "vx", "left"), (right, "|vy|", "right")):
        for value in sections:
            where = {"y": value} if dim == "x" else {"x": value}
            _draw(curves, ax, steady, field, panel, "steady", **where)
        ax.set_xlabel(_coord_label(steady, dim))
        ax.grid(alpha=0.3)
        _legend(ax)
    kind = "horizontal sections (x >= 0)" if dim == "x" else "vertical sections"
    left.set_title(f"vx, {kind}")
    right.set_title(f"|vy|, {kind}")
    fig.suptitle(f"Fig. {number}: velocity in {kind}\n{_scene_line(steady)}")
    return _finish(fig, number, stem, caption, out_dir, curves)


def fig10_velocity_horizontal_sections(steady: xr.Dataset, out_dir=DEFAULT_OUT) -> Path:
    """Fig. 10: vx and |vy| vs x at fixed y."""
    bottom = plotting.section_data(steady, "|vy|", y=0.01)
    caption = (f"vx (left) and |vy| (right) against x at fixed y; max |vy| = "
               f"{float(abs(steady['vy']).max()):.3g} overall, {float(bottom.max()):.3g} on "
               "the row y = 0.01. "
               "Paper: both vanish at the wall, grow downstream, |vy| largest at y = 0.01 "
               "and parabolic high up.")
    return _velocity_panels(steady, 10, "velocity_horizontal_sections", HORIZONTAL, "x",
                            caption, out_dir)


def fig11_velocity_vertical_sections(steady: xr.Dataset, out_dir=DEFAULT_OUT) -> Path:
    """Fig. 11: vx and |vy| vs y at fixed x."""
    axis = plotting.section_data(steady, "|vy|", x=0.0)
    caption = (f"vx (left) and |vy| (right) against y at fixed x; on the axis |vy| rises from "
               f"{float(axis.isel(y=-1)):.3g} at the top to {float(axis.isel(y=0)):.3g} at the "
               "outlet. Paper: |vy| smaller toward the wall, rising sharply with decreasing y "
               "on the axis; vx complex, sections end at the wall.")
    return _velocity_panels(steady, 11, "velocity_vertical_sections", VERTICAL, "y", caption,
                            out_dir)


# -- Figs. 12-13: constant against variable viscosity -----------------------------

def _compare_line(steady, constant) -> str:
    return (f"solid: {_scene_line(steady)}\ndashed: {_scene_line(constant)}")


def fig12_constant_vs_variable_velocity(steady: xr.Dataset, constant: xr.Dataset,
                                        out_dir=DEFAULT_OUT) -> Path:
    """Fig. 12: vx, |vy| for variable (solid) and constant eta0 (dashed) viscosity.

    Top row: against x at y = 0.6, 0.2, 0.01; bottom row: against y at x = 0.1, 0.3.
    """
    ys, xs = (0.6, 0.2, 0.01), (0.1, 0.3)
    fig = Figure(figsize=(12, 10), layout="constrained")
    axes = fig.subplots(2, 2)
    curves = Curves()
    for col, field in enumerate(("vx", "|vy|")):
        for row, (dim, sections) in enumerate((("x", ys), ("y", xs))):
            ax = axes[row, col]
            panel = f"{field} vs {dim}"
            for k, value in enumerate(sections):
                where = {"y": value} if dim == "x" else {"x": value}
                sec = "y" if dim == "x" else "x"
                at = float(plotting.section_data(steady, field, **where)[sec])
                for ds, name, style in ((steady, "steady", "-"), (constant, "constant", "--")):
                    kind = "variable" if name == "steady" else "constant"
                    _draw(curves, ax, ds, field, panel, name, color=f"C{k}", linestyle=style,
                          label=f"{sec} = {at:.3g}, {kind}", **where)
            ax.set_xlabel(_coord_label(steady, dim))
            ax.set_title(f"{field}, {'horizontal sections (x >= 0)' if dim == 'x' else 'vertical sections'}")
            ax.grid(alpha=0.3)
            _legend(ax, ncol=3 if dim == "x" else 2)
    fig.suptitle(f"Fig. 12: velocity, variable (solid) vs constant (dashed) viscosity\n"
                 f"{_compare_line(steady, constant)}", fontsize=10)
    ratio = float(abs(steady["vy"]).max() / abs(constant["vy"]).max())
    lower = float(np.mean((abs(steady["vy"]) <= abs(constant["vy"])).values[
        steady["mask"].values == 1]))
    caption = (f"vx and |vy|, variable (solid) vs constant eta = eta0 (dashed) viscosity; "
               f"max |vy| ratio variable/constant = {ratio:.3g}, |vy| lower in {lower:.0%} of "
               "cells. Paper: velocities lower everywhere with variable viscosity, little "
               "difference at y = 0.6.")
    return _finish(fig, 12, "constant_vs_variable_velocity", caption, out_dir, curves)


def fig13_constant_vs_variable_J(steady: xr.Dataset, constant: xr.Dataset,
                                 out_dir=DEFAULT_OUT) -> Path:
    """Fig. 13: J for variable (solid) and constant eta0 (dashed) viscosity."""
    ys, xs = (0.6, 0.2, 0.01), (0.0, 0.2)
    fig = Figure(figsize=(12, 5.6), layout="constrained")
    left, right = fig.subplots(1, 2)
    curves = Curves()
    for ax, dim, sections, panel in ((left, "x", ys, "left"), (right, "y", xs, "right")):
        for k, value in enumerate(sections):
            where = {"y": value} if dim == "x" else {"x": value}
            sec = "y" if dim == "x" else "x"
            at = float(plotting.section_data(steady, "J", **where)[sec])
            for ds, name, style in ((steady, "steady", "-"), (constant, "constant", "--")):
                kind = "variable" if name == "steady" else "constant"
                _draw(curves, ax, ds, "J", panel, name, color=f"C{k}", linestyle=style,
                      label=f"{sec} = {at:.3g}, {kind}", **where)
        ax.set_xlabel(_coord_label(steady, dim))
        ax.grid(alpha=0.3)
        _legend(ax, ncol=3 if dim == "x" else 2)
    left.set_title("horizontal sections (x >= 0)")
    right.set_title("vertical sections")
    fig.suptitle(f"Fig. 13: microinertia, variable (solid) vs constant (dashed) viscosity\n"
                 f"{_compare_line(steady, constant)}", fontsize=10)
    inside = steady["mask"].values == 1
    lower = float(np.mean((steady["J"] <= constant["J"]).values[inside]))
    caption = (f"J, variable (solid) vs constant eta = eta0 (dashed) viscosity; J lower with "
               f"variable viscosity in {lower:.0%} of cells, outlet mean J "
               f"{float(_outlet_mean_J(steady)):.3g} vs {float(_outlet_mean_J(constant)):.3g}. "
               "Paper: J smaller in all sections with variable viscosity.")
    return _finish(fig, 13, "constant_vs_variable_J", caption, out_dir, curves)


# -- Fig. 14: several lam --------------------------------------------------------

def fig14_J_for_several_lam(lam: xr.Dataset, constant: xr.Dataset | None = None,
                            out_dir=DEFAULT_OUT) -> Path:
    """Fig. 14: J at y = 0.01 vs x (left) and at x = 0.2 vs y (right), one curve per lam.

    ``constant`` (eta = eta0), when given, is added as a dashed black reference.
    """
    fig = Figure(figsize=(12, 5.4), layout="constrained")
    left, right = fig.subplots(1, 2)
    curves = Curves()
    for ax, where, dim, panel in ((left, {"y": 0.01}, "x", "left"),
                                  (right, {"x": 0.2}, "y", "right")):
        before = len(ax.lines)
        plotting.sweep_sections(lam, "J", "lam", ax=ax, **where)
        lines = ax.lines[before:]
        for i, line in enumerate(lines):      # one line per lam, in order
            value = float(lam["lam"].values[i])
            coords, values = line.get_data()
            for c, v in zip(coords, values):
                curves.rows.append({"panel": panel, "dataset": "lam", "field": "J",
                                    "section": "y" if dim == "x" else "x",
                                    "requested": next(iter(where.values())),
                                    "label": line.get_label(), "case": f"lam={value:g}",
                                    "case_value": value, "along": dim,
                                    "coordinate": float(c), "value": float(v)})
        if constant is not None:
            plotting.section(constant, "J", ax=ax, color="k", linestyle="--",
                             label="eta = eta0 (constant)", **where)
            curves.record(ax, panel, "constant", "J", dim, next(iter(where.values())))
        sec, val = next(iter(where.items()))
        ax.set_title(f"{'horizontal' if sec == 'y' else 'vertical'} section {sec} = {val:g}")
        ax.set_xlabel(_coord_label(lam, dim))
        ax.grid(alpha=0.3)
        _legend(ax)
    fig.suptitle(f"Fig. 14: microinertia for several lam\n{_scene_line(lam)}")
    outlet = _outlet_mean_J(lam)
    means = ", ".join(f"{v:.3g}" for v in outlet.values)
    steps = np.diff(outlet.values)
    trend = ("rises" if np.all(steps > 0) else "falls" if np.all(steps < 0)
             else "is not monotone")
    caption = (f"J at y = 0.01 against x (left) and at x = 0.2 against y (right) for lam = "
               f"{', '.join(f'{v:g}' for v in lam['lam'].values)} (dashed: eta = eta0); "
               f"outlet mean J = {means}: here it {trend} with lam. Paper: larger lam lowers "
               "J at the outlet, J close to J* over almost the whole outlet at lam = 0.2.")
    return _finish(fig, 14, "J_for_several_lam", caption, out_dir, curves)


# -- all of it -------------------------------------------------------------------

def make_figures(ds: dict[str, xr.Dataset], out_dir) -> dict[int, Path]:
    """Every figure from the datasets; writes figures.json.  Returns number -> PNG path."""
    steady, constant, lam, transient = (ds[k] for k in ("steady", "constant", "lam",
                                                         "transient"))
    FIGURES.clear()
    paths = {
        3: fig03_abs_vx_maps(transient, out_dir=out_dir),
        4: fig04_abs_vy_maps(transient, out_dir=out_dir),
        5: fig05_steady_p_and_J_maps(steady, out_dir=out_dir),
        6: fig06_cross_sections(steady, out_dir=out_dir),
        7: fig07_pressure_sections(steady, out_dir=out_dir),
        8: fig08_J_sections(steady, out_dir=out_dir),
        9: fig09_eta_sections(steady, out_dir=out_dir),
        10: fig10_velocity_horizontal_sections(steady, out_dir=out_dir),
        11: fig11_velocity_vertical_sections(steady, out_dir=out_dir),
        12: fig12_constant_vs_variable_velocity(steady, constant, out_dir=out_dir),
        13: fig13_constant_vs_variable_J(steady, constant, out_dir=out_dir),
        14: fig14_J_for_several_lam(lam, constant, out_dir=out_dir),
    }
    with open(Path(out_dir) / "figures.json", "w") as f:
        json.dump({str(k): FIGURES[k] for k in sorted(FIGURES)}, f, indent=2)
    return paths


def key_numbers(ds: dict[str, xr.Dataset]) -> dict[str, dict[str, float]]:
    """Numbers worth checking, grouped per dataset (printed as RESULT lines)."""
    steady, constant, lam, transient = (ds[k] for k in ("steady", "constant", "lam",
                                                         "transient"))
    out = {}
    for name, d in (("steady", steady), ("constant", constant)):
        out[name] = {f"{name}_max_abs_vy": float(abs(d["vy"]).max()),
                     f"{name}_max_abs_vx": float(abs(d["vx"]).max()),
                     f"{name}_max_p": float(d["p"].max()),
                     f"{name}_outlet_mean_J": float(_outlet_mean_J(d)),
                     f"{name}_outlet_centre_J": _outlet_centre_J(d),
                     f"{name}_min_J": float(d["J"].min()),
                     f"{name}_wall_time_s": float(d.attrs["wall_time_s"])}
    means = _outlet_mean_J(lam)
    out["lam"] = {f"outlet_mean_J_lam{float(v):g}": float(m)
                  for v, m in zip(lam["lam"].values, means.values)}
    out["lam"]["lam_study_wall_time_s"] = float(lam.attrs["study_wall_time_s"])
    last = paper_snapshots(transient).isel(time=-1)           # t = 105, the paper's fourth
    out["transient"] = {"transient_max_abs_vx_t1": float(abs(transient["vx"].isel(time=0)).max()),
                        "transient_max_abs_vy_t4": float(abs(last["vy"]).max()),
                        "transient_max_abs_vx_t4": float(abs(last["vx"]).max()),
                        "transient_max_p_t4": float(last["p"].max()),
                        "transient_wall_time_s": float(transient.attrs["wall_time_s"])}
    if int(transient.attrs["n"]) == int(steady.attrs["n"]):
        diff = np.nanmax(np.abs(last["vy"].values - steady["vy"].values))
        out["transient"]["transient_t4_vs_steady_vy_rel"] = float(
            diff / float(abs(steady["vy"]).max()))
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="reproduce the paper's Figs. 3-14")
    parser.add_argument("--n", type=int, default=200, help="grid of the steady cases (paper: 200)")
    parser.add_argument("--transient-n", type=int, default=None,
                        help="grid of the start-up transient (default: --n)")
    parser.add_argument("--quick", action="store_true", help="n = 30, transient n = 20")
    parser.add_argument("--out-dir", default=str(DEFAULT_OUT))
    parser.add_argument("--workers", type=int, default=1, help="processes for the lam sweep")
    parser.add_argument("--reuse", action="store_true",
                        help="load datasets already in --out-dir computed with the same scene")
    args = parser.parse_args(argv)
    n, transient_n = (30, 20) if args.quick else (args.n, args.transient_n or args.n)
    out_dir = Path(args.out_dir)
    t0 = time.perf_counter()
    datasets = compute_datasets(n, transient_n, out_dir, workers=args.workers, reuse=args.reuse)
    t1 = time.perf_counter()
    paths = make_figures(datasets, out_dir)
    t2 = time.perf_counter()
    for number, path in paths.items():
        print(f"Fig. {number:2d}: {path}")
    for group in key_numbers(datasets).values():
        print("RESULT " + " ".join(f"{k}={v:.6g}" for k, v in group.items()))
    print(f"RESULT datasets_time_s={t1 - t0:.3f} figures_time_s={t2 - t1:.3f}")
    print(f"figures.json, datasets and curves in {out_dir}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
