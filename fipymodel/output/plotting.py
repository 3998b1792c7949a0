"""Plots of result Datasets (never live FiPy objects), with matplotlib.

Every function takes a Dataset from :func:`fipymodel.solve` (dims ``(y, x)``,
NaN outside the medium, a ``mask`` variable, the scene in the attributes; a
``time`` dimension for transients, leading swept dimensions from
:func:`fipymodel.sweep`), draws on ``ax`` (a new figure when omitted) and
returns the Axes.  Nothing calls ``plt.show``::

    import fipymodel as fm
    from fipymodel import plotting
    ds = fm.solve(fm.scene("paper", n=50))
    ax = plotting.field_map(ds, "speed", streamlines=True)
    plotting.save(ax.figure, "out/speed.png")

Besides the data variables, the derived fields ``speed``, ``|vx|`` and
``|vy|`` can be plotted.  One-sign fields (``ONE_SIGN_FIELDS``: J, eta,
speed, |vx|, |vy|, Phi; any other field of one sign, such as T >= 0 or a
one-signed p) are drawn on a sequential map (viridis) over their range; signed
fields (``SIGNED_FIELDS``: vx, omega, the half-vorticity; any field taking
both signs, such as p) on a diverging map (RdBu_r) centred on 0.  The axes
read ``x`` and ``y``, with their units where they are not ``1``.  One case of a
study or one time of a transient is chosen with
:func:`fipymodel.output.selection.select_case`; :func:`animate` writes a GIF
of a transient.
"""

from __future__ import annotations

import itertools
import os
import textwrap
from pathlib import Path

import numpy as np
import xarray as xr

from fipymodel.geometry.shapes import Funnel, GeometryError
from fipymodel.scenes.parameters import ParameterError
from fipymodel.output.animation import animate
from fipymodel.output.dataset import FIELD_META
from fipymodel.output.storage import OutputError, write_file
from fipymodel.output.selection import (GRID_DIMS, case_dims, cell_edges, default_field,
                                        field_array, field_names, field_plane, medium_mask,
                                        read_result, select_case)

__all__ = ["field_names", "field_array", "field_map", "colour_scale", "draw_geometry",
           "section_data", "section", "sweep_sections", "draw_sections", "save", "plot_file",
           "animate", "SIGNED_FIELDS", "ONE_SIGN_FIELDS"]

#: fields whose sign is their meaning: a diverging map centred on 0 even when one-signed
SIGNED_FIELDS = ("vx", "omega", "half_vorticity")
#: fields of one sign by definition: a sequential map even where round-off crosses 0
ONE_SIGN_FIELDS = ("J", "eta", "speed", "|vx|", "|vy|", "Phi")


# -- cells and labels -----------------------------------------------------------

def _nearest(centres: np.ndarray, value: float) -> int:
    """Index of the cell centre nearest ``value``; a tie (a cell edge) goes to the lower one."""
    distance = np.abs(centres - float(value))
    return int(np.flatnonzero(distance <= distance.min() + 1e-9 * abs(centres[1] - centres[0]))[0])


def _long_name(da: xr.DataArray) -> str:
    """``long_name``, else the name's standard one (transients may lack attributes)."""
    return da.attrs.get("long_name") or FIELD_META.get(str(da.name), (str(da.name),))[0]


def _label(da: xr.DataArray) -> str:
    """``long name [units]``, wrapped to fit beside a colour bar."""
    return textwrap.fill(f"{_long_name(da)} [{da.attrs.get('units', '1')}]", 40)


def _axis_label(data, name: str) -> str:
    """A coordinate's name with its units where they are not 1: ``x``, or ``x [m]``."""
    units = data[name].attrs.get("units") if name in data.coords else None
    return f"{name} [{units}]" if units and str(units).strip() != "1" else name


def _fmt(value) -> str:
    return f"{value:.4g}" if isinstance(value, (float, np.floating)) else str(value)


def _title(ds: xr.Dataset, da: xr.DataArray) -> str:
    """Long name, scene, n and the value of every selected (scalar) coordinate."""
    parts = [f"{_long_name(da)}: {ds.attrs.get('name', 'result')}"
             f", n = {ds.attrs.get('n', '?')}"]
    for name, coord in da.coords.items():
        if coord.ndim == 0 and name not in GRID_DIMS:
            parts.append(f"{'t' if name == 'time' else name} = {_fmt(coord.item())}")
    return ", ".join(parts)


def _axes(ax):
    if ax is None:
        import matplotlib.pyplot as plt
        _, ax = plt.subplots()
    return ax


# -- geometry --------------------------------------------------------------------

def _outline(attrs) -> np.ndarray | None:
    """Closed polygon of the scene's geometry (the ``shape`` attribute's vertices, JSON
    text, else the funnel of H, L, L0, H1), None for a user mask."""
    from fipymodel.geometry.polygon import Polygon
    from fipymodel.scenes.files import RENAMED_ATTRS
    if str(attrs.get(RENAMED_ATTRS.get("mask", "mask"), attrs.get("mask", "none"))) != "none":
        return None                                                  # a user mask
    try:
        vertices = Polygon.vertices_from_text(str(attrs.get("shape", "none")))
    except (TypeError, ValueError):
        return None
    half = str(attrs.get("geometry", "plane")) == "axisymmetric"
    if vertices is not None:
        outline = np.array(vertices + vertices[:1], dtype=float)
        return np.column_stack([np.maximum(outline[:, 0], 0.0), outline[:, 1]]) if half else outline
    try:
        g = Funnel(H=float(attrs["H"]), L=float(attrs["L"]), L0=float(attrs["L0"]),
                   H1=float(attrs["H1"]))
    except (KeyError, TypeError, ValueError, GeometryError):
        return None
    left = 0.0 if half else None            # the half section ends on the axis r = 0
    if g.is_channel:
        points = [(-g.L, 0), (g.L, 0), (g.L, g.H), (-g.L, g.H)]
    else:
        points = [(-g.L0, 0), (g.L0, 0), (g.L, g.H2), (g.L, g.H), (-g.L, g.H), (-g.L, g.H2)]
    if left is not None:
        points = [(0.0, 0)] + [(x, y) for x, y in points if x > 0] + [(0.0, g.H)]
    return np.array(points + points[:1], dtype=float)


def _mask_walls(ds: xr.Dataset) -> np.ndarray:
    """Segments ``(k, 2, 2)`` of the faces between medium and non-medium cells."""
    padded = np.pad(medium_mask(ds), 1)
    xe, ye = cell_edges(ds["x"].values), cell_edges(ds["y"].values)
    j, i = np.nonzero(padded[1:-1, 1:] != padded[1:-1, :-1])      # vertical faces
    vertical = np.stack([np.c_[xe[i], ye[j]], np.c_[xe[i], ye[j + 1]]], axis=1)
    j, i = np.nonzero(padded[1:, 1:-1] != padded[:-1, 1:-1])      # horizontal faces
    horizontal = np.stack([np.c_[xe[i], ye[j]], np.c_[xe[i + 1], ye[j]]], axis=1)
    return np.concatenate([vertical, horizontal])


def draw_geometry(ds: xr.Dataset, ax=None, color="k"):
    """The geometry's outline (dashed) and the stair-step walls of the mask (solid)."""
    from matplotlib.collections import LineCollection
    ax = _axes(ax)
    ax.add_collection(LineCollection(_mask_walls(ds), colors=color, linewidths=1.0,
                                     label="grid walls"))
    outline = _outline(ds.attrs)
    if outline is not None:
        ax.plot(outline[:, 0], outline[:, 1], color=color, linestyle="--", linewidth=0.8,
                label="geometry")
    xe, ye = cell_edges(ds["x"].values), cell_edges(ds["y"].values)
    ax.set_xlim(xe[0], xe[-1])
    ax.set_ylim(ye[0], ye[-1])
    ax.set_aspect("equal")
    ax.set_xlabel(_axis_label(ds, "x"))
    ax.set_ylabel(_axis_label(ds, "y"))
    return ax


# -- maps ------------------------------------------------------------------------

def colour_scale(field: str, values, vmin: float | None = None, vmax: float | None = None,
                 cmap: str | None = None) -> tuple[float, float, str, bool]:
    """``(vmin, vmax, cmap, centred)`` for drawing ``values`` (NaN ignored) of ``field``.

    Without ``cmap``, a signed field (in ``SIGNED_FIELDS``, or not in
    ``ONE_SIGN_FIELDS`` and taking both signs, or given limits on both sides
    of 0) gets ``RdBu_r`` centred on 0: a missing limit mirrors the other
    one, or both are +-max|values|.  Otherwise (a one-sign field, any field
    of one sign, or a ``cmap`` given) the missing limits are the data's range
    and the map is ``cmap`` (default ``viridis``).
    """
    _check_cmap(cmap)
    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    low, high = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    straddles = low < 0 < high or (vmin is not None and vmax is not None
                                   and float(vmin) < 0 < float(vmax))
    signed = cmap is None and (field in SIGNED_FIELDS
                               or (field not in ONE_SIGN_FIELDS and straddles))
    if signed:
        limits = [abs(v) for v in (vmin, vmax) if v is not None]
        limit = (limits[0] if limits else max(abs(low), abs(high))) or 1.0
        low, high = -limit, limit
    given = vmin is not None or vmax is not None
    vmin = low if vmin is None else float(vmin)
    vmax = high if vmax is None else float(vmax)
    if not vmin < vmax:
        if given:
            raise ParameterError(f"vmin={vmin!r} must be below vmax={vmax!r}")
        vmin, vmax = vmin - 0.5, vmax + 0.5                  # a constant field
    return vmin, vmax, cmap or ("RdBu_r" if signed else "viridis"), signed and vmin < 0 < vmax


def _check_cmap(cmap) -> None:
    """None, a Colormap or a registered name; else ParameterError listing the names."""
    import matplotlib
    if cmap is None or isinstance(cmap, matplotlib.colors.Colormap) or cmap in matplotlib.colormaps:
        return
    names = sorted((n for n in matplotlib.colormaps if not n.endswith("_r")), key=str.lower)
    raise ParameterError(f"cmap={cmap!r} is not a matplotlib colour map; allowed: "
                         f"{', '.join(names)} (each also reversed, with _r)")


def field_map(ds: xr.Dataset, field: str, ax=None, time=None, streamlines: bool = False,
              cmap: str | None = None, log: bool = False, title: str | None = None,
              vmin: float | None = None, vmax: float | None = None, colorbar: bool = True):
    """Colour map of ``field`` on the masked grid with the walls and a colorbar.

    ``time``: the snapshot nearest this time (default: the last) of a
    transient; ``log``: logarithmic colours (non-positive values left blank);
    ``streamlines``: streamlines of (vx, vy) on top; ``vmin``, ``vmax``,
    ``cmap``: the colour range and map, defaults as :func:`colour_scale`
    (signed fields on ``RdBu_r`` centred on 0, a ``TwoSlopeNorm``);
    ``colorbar=False``: no colour bar.
    """
    from matplotlib.colors import LogNorm, Normalize, TwoSlopeNorm
    da = field_plane(field_array(ds, field), time)
    ax = _axes(ax)
    values = np.ma.masked_invalid(da.values)
    if log:
        _check_cmap(cmap)
        values = np.ma.masked_less_equal(values, 0.0)
        if values.count() == 0:
            raise ParameterError(f"log=True needs positive values, but {field!r} has none")
        norm = LogNorm(vmin=values.min() if vmin is None else vmin,
                       vmax=values.max() if vmax is None else vmax)
        cmap = cmap or "viridis"
    else:
        vmin, vmax, cmap, centred = colour_scale(field, values.filled(np.nan), vmin, vmax, cmap)
        norm = TwoSlopeNorm(0.0, vmin, vmax) if centred else Normalize(vmin, vmax)
    mesh = ax.pcolormesh(cell_edges(da["x"].values), cell_edges(da["y"].values), values,
                         cmap=cmap, norm=norm, shading="flat")
    if colorbar:
        ax.figure.colorbar(mesh, ax=ax, label=_label(da))
    if streamlines:
        _streamlines(ds, ax, time)
    draw_geometry(ds, ax)
    ax.set_title(_title(ds, da) if title is None else title)
    return ax


def _streamlines(ds: xr.Dataset, ax, time=None):
    """Streamlines of (vx, vy); NaN cells (outside the medium) stop them."""
    if "vx" not in ds or "vy" not in ds:
        raise ParameterError("streamlines need the fields vx and vy; "
                             f"available: {', '.join(field_names(ds))}")
    vx, vy = (field_plane(ds[name], time) for name in ("vx", "vy"))
    ax.streamplot(vx["x"].values, vx["y"].values, np.ma.masked_invalid(vx.values),
                  np.ma.masked_invalid(vy.values), color="w", density=1.2,
                  linewidth=0.7, arrowsize=0.7)


# -- sections --------------------------------------------------------------------

def section_data(ds: xr.Dataset, field: str, y=None, x=None, right_half: bool = True,
                 time=None) -> xr.DataArray:
    """What :func:`section` draws: the cell row nearest ``y`` (x >= 0 only when
    ``right_half``) or the column nearest ``x`` of ``field``, NaN dropped.

    A value on a cell edge takes the row below (the column to the left).
    """
    if (y is None) == (x is None):
        raise ParameterError("give exactly one of y= (horizontal section) "
                             "or x= (vertical section)")
    da = field_plane(field_array(ds, field), time)
    if y is not None:
        line = da.isel(y=_nearest(da["y"].values, y))
        if right_half:
            line = line.isel(x=line["x"].values >= 0)
        along = "x"
    else:
        line = da.isel(x=_nearest(da["x"].values, x))
        along = "y"
    return line.dropna(along)


def section(ds: xr.Dataset, field: str, y=None, x=None, ax=None, label: str | None = None,
            right_half: bool = True, time=None, **kw):
    """Profile of ``field`` along the cell row nearest ``y`` or the column nearest ``x``.

    The data are :func:`section_data`'s; horizontal sections keep x >= 0 when
    ``right_half`` (as the paper shows them); ``kw`` goes to ``ax.plot``.
    """
    line = section_data(ds, field, y=y, x=x, right_half=right_half, time=time)
    along = "x" if y is not None else "y"
    across = "y" if y is not None else "x"
    if label is None:
        label = f"{across} = {line[across].item():.3g}"
    ax = _axes(ax)
    ax.plot(line[along].values, line.values, label=label, **kw)
    ax.set_xlabel(_axis_label(line, along))
    ax.set_ylabel(_label(line))
    return ax


def sweep_sections(ds: xr.Dataset, field: str, dim: str, y=None, x=None, ax=None):
    """One section per value of the swept dimension ``dim``, with a legend."""
    if dim not in ds.dims or dim in GRID_DIMS:
        swept = [d for d in ds.dims if d not in GRID_DIMS]
        raise ParameterError(f"dimension {dim!r} is not swept in this dataset; "
                             f"swept: {', '.join(map(str, swept)) or 'none'}")
    ax = _axes(ax)
    for i, value in enumerate(ds[dim].values):
        section(ds.isel({dim: i}), field, y=y, x=x, ax=ax, label=f"{dim} = {_fmt(value)}")
    ax.legend()
    return ax


def draw_sections(ds: xr.Dataset, ys=(), xs=(), ax=None):
    """The section lines (nearest cell rows and columns) drawn over the geometry."""
    ax = draw_geometry(ds, ax)
    mask = medium_mask(ds)
    x, y = ds["x"].values, ds["y"].values
    xe, ye = cell_edges(x), cell_edges(y)
    for value in ys:
        j = _nearest(y, value)
        cells = np.flatnonzero(mask[j])
        if cells.size == 0:
            raise ParameterError(f"the row y = {y[j]:.3g} has no medium cell")
        ax.plot([xe[cells[0]], xe[cells[-1] + 1]], [y[j], y[j]], color="C3")
        ax.annotate(f"y = {y[j]:.3g}", (xe[cells[0]], y[j]), fontsize=8, color="C3",
                    xytext=(2, 2), textcoords="offset points", va="bottom")
    for value in xs:
        i = _nearest(x, value)
        cells = np.flatnonzero(mask[:, i])
        if cells.size == 0:
            raise ParameterError(f"the column x = {x[i]:.3g} has no medium cell")
        ax.plot([x[i], x[i]], [ye[cells[0]], ye[cells[-1] + 1]], color="C0")
        ax.annotate(f"x = {x[i]:.3g}", (x[i], ye[cells[0]]), fontsize=8, color="C0",
                    xytext=(2, 2), textcoords="offset points", ha="left")
    return ax


# -- files -----------------------------------------------------------------------

def save(fig, path) -> Path:
    """Save ``fig`` (a Figure or an Axes) with a tight bounding box; parent dirs made.

    Written atomically (:func:`fipymodel.output.storage.write_file`): a full disk
    or a kill leaves the previous image; a failed write raises OutputError."""
    path = Path(path)
    _check_image_path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create the folder {str(path.parent)!r} for the image "
                          f"{str(path)!r}: {exc.strerror or exc}") from exc
    fig = getattr(fig, "figure", fig)
    return write_file(path, lambda tmp: fig.savefig(tmp, format=path.suffix[1:].lower(),
                                                    bbox_inches="tight", dpi=120), what="image")


def plot_file(path, field: str | None = None, out=None, streamlines: bool = False,
              sel: dict | None = None, time=None, cmap: str | None = None) -> Path:
    """Map of ``field`` (default: J if present, else speed) from a result file
    to a PNG.

    ``out``: the image, replaced if it exists (the caller named it); default
    ``FILE.png`` beside the result, or if that exists the first free name of
    ``FILE-1.png``, ``FILE-2.png``, ... (never replaced, as ``fipymodel run``
    names its results).  ``sel`` and ``time`` choose a case and a snapshot as
    :func:`~fipymodel.output.selection.select_case` does: a study needs a value
    of every case dimension in ``sel`` (else ParameterError naming its cases);
    without ``time`` a transient shows its last snapshot, and the title says
    so.  Returns the path written.
    """
    from matplotlib.figure import Figure
    path = Path(path)
    target = path.with_suffix(".png") if out is None else Path(out)
    _check_image_path(target)
    if target.exists() and path.exists() and os.path.samefile(target, path):
        raise ParameterError(f"the image {str(target)!r} would replace the result file it draws; "
                             "give another name with out= (--out)")
    ds = select_case(read_result(path), sel, time=time)
    notes = []
    if "time" in ds.dims:
        notes.append(f"last of {ds.sizes['time']} snapshots")
    field = default_field(ds) if field is None else field
    fig = Figure(figsize=(6.4, 5.4))
    ax = field_map(ds, field, ax=fig.add_subplot(), streamlines=streamlines, cmap=cmap)
    if notes:
        ax.set_title(f"{ax.get_title()}\n({'; '.join(notes)})")
    if out is not None:
        return save(fig, target)
    return new_file(target, lambda free: save(fig, free))


def free_name(base) -> Path:
    """``base``, or if it exists the first free ``STEM-1.SUFFIX``, ``STEM-2.SUFFIX``, ...,
    claimed at once by an exclusive create (an empty file) so that no other process
    takes it; OutputError if the folder cannot be written."""
    base = Path(base)
    for k in itertools.count():
        target = base if k == 0 else base.with_name(f"{base.stem}-{k}{base.suffix}")
        try:
            with open(target, "x"):
                return target
        except FileExistsError:
            continue
        except OSError as exc:                 # a read-only folder, a full disk
            raise OutputError(f"cannot write output file {str(target)!r}: "
                              f"{exc.strerror or exc}") from exc


def new_file(base, write) -> Path:
    """``write(path)`` to the first free name of ``base`` (:func:`free_name`: never
    replaces a file); the claimed name is released if the write fails."""
    target = free_name(base)
    try:
        return write(target)
    except BaseException:
        target.unlink(missing_ok=True)
        raise


def _check_image_path(out: Path) -> None:
    """An image file name (not a directory) whose extension matplotlib can write."""
    from matplotlib.backend_bases import FigureCanvasBase
    formats = sorted(FigureCanvasBase.get_supported_filetypes())
    if out.is_dir() or out.suffix.lstrip(".").lower() not in formats:
        why = "it is a directory" if out.is_dir() else f"extension {out.suffix or '(none)'}"
        raise ParameterError(f"cannot write an image to {str(out)!r} ({why}); give a file name "
                             f"ending in one of {', '.join('.' + f for f in formats)}")
