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
``|vy|`` can be plotted.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from fipymodel.geometry.shapes import Funnel, GeometryError
from fipymodel.scenes.parameters import ParameterError
from fipymodel.output.dataset import FIELD_META

__all__ = ["field_names", "field_array", "field_map", "draw_geometry", "section_data",
           "section", "sweep_sections", "draw_sections", "save", "plot_file"]

#: derived fields: name -> (long name, function of the Dataset)
DERIVED = {
    "speed": ("speed |v|", lambda ds: np.hypot(ds["vx"], ds["vy"])),
    "|vx|": ("|horizontal velocity|", lambda ds: abs(ds["vx"])),
    "|vy|": ("|vertical velocity|", lambda ds: abs(ds["vy"])),
}
GRID_DIMS = ("y", "x")


# -- data access -----------------------------------------------------------------

def field_names(ds: xr.Dataset) -> list[str]:
    """The fields that can be plotted: gridded variables and derived ones."""
    names = [str(v) for v in ds.data_vars
             if v != "mask" and set(GRID_DIMS) <= set(ds[v].dims)]
    if "vx" in names and "vy" in names:
        names += list(DERIVED)
    return names


def field_array(ds: xr.Dataset, field: str) -> xr.DataArray:
    """The field as a DataArray with ``long_name`` and ``units``, or ParameterError."""
    available = field_names(ds)
    if field not in available:
        raise ParameterError(f"field {field!r} is not in this dataset; "
                             f"available: {', '.join(available)}")
    if field in DERIVED:
        long_name, compute = DERIVED[field]
        da = compute(ds)
        da.attrs = {"long_name": long_name, "units": ds["vx"].attrs.get("units", "1")}
        return da.rename(field)
    return ds[field]


def _plane(da: xr.DataArray, time=None) -> xr.DataArray:
    """One (y, x) plane: the snapshot nearest ``time`` (default: the last)."""
    if "time" in da.dims:
        da = da.isel(time=-1) if time is None else da.sel(time=time, method="nearest")
    elif time is not None:
        raise ParameterError(f"time={time!r} given, but the dataset has no time dimension "
                             "(a steady result)")
    extra = [d for d in da.dims if d not in GRID_DIMS]
    if extra:
        raise ParameterError(
            f"{da.name!r} has the extra dimensions {extra}: select one case first, "
            f"e.g. ds.isel({extra[0]}=0), or use sweep_sections")
    return da.transpose(*GRID_DIMS)


def _mask(ds: xr.Dataset) -> np.ndarray:
    """The (y, x) medium mask as booleans (the same for every time and case)."""
    mask = ds["mask"]
    return mask.isel({d: 0 for d in mask.dims if d not in GRID_DIMS}).transpose(
        *GRID_DIMS).values.astype(bool)


def _edges(centres: np.ndarray) -> np.ndarray:
    """Cell edges of a uniform grid from its cell centres."""
    h = centres[1] - centres[0]
    return np.concatenate([[centres[0] - h / 2], centres + h / 2])


def _nearest(centres: np.ndarray, value: float) -> int:
    """Index of the cell centre nearest ``value``; a tie (a cell edge) goes to the lower one."""
    distance = np.abs(centres - float(value))
    return int(np.flatnonzero(distance <= distance.min() + 1e-9 * abs(centres[1] - centres[0]))[0])


def _long_name(da: xr.DataArray) -> str:
    """``long_name``, else the name's standard one (transients may lack attributes)."""
    return da.attrs.get("long_name") or FIELD_META.get(str(da.name), (str(da.name),))[0]


def _label(da: xr.DataArray) -> str:
    return f"{_long_name(da)} [{da.attrs.get('units', '1')}]"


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
    if str(attrs.get("mask", "none")) != "none":
        return None
    try:
        vertices = Polygon.vertices_from_text(str(attrs.get("shape", "none")))
    except (TypeError, ValueError):
        return None
    if vertices is not None:
        return np.array(vertices + vertices[:1], dtype=float)
    try:
        g = Funnel(H=float(attrs["H"]), L=float(attrs["L"]), L0=float(attrs["L0"]),
                   H1=float(attrs["H1"]))
    except (KeyError, TypeError, ValueError, GeometryError):
        return None
    if g.is_channel:
        points = [(-g.L, 0), (g.L, 0), (g.L, g.H), (-g.L, g.H)]
    else:
        points = [(-g.L0, 0), (g.L0, 0), (g.L, g.H2), (g.L, g.H), (-g.L, g.H), (-g.L, g.H2)]
    return np.array(points + points[:1], dtype=float)


def _mask_walls(ds: xr.Dataset) -> np.ndarray:
    """Segments ``(k, 2, 2)`` of the faces between medium and non-medium cells."""
    padded = np.pad(_mask(ds), 1)
    xe, ye = _edges(ds["x"].values), _edges(ds["y"].values)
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
    xe, ye = _edges(ds["x"].values), _edges(ds["y"].values)
    ax.set_xlim(xe[0], xe[-1])
    ax.set_ylim(ye[0], ye[-1])
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    return ax


# -- maps ------------------------------------------------------------------------

#: fields whose sign is their meaning: drawn on a diverging map centred on 0
SIGNED_FIELDS = ("omega", "half_vorticity")


def field_map(ds: xr.Dataset, field: str, ax=None, time=None, streamlines: bool = False,
              cmap: str | None = None, log: bool = False, title: str | None = None):
    """Colour map of ``field`` on the masked grid with the walls and a colorbar.

    ``time``: the snapshot nearest this time (default: the last) of a
    transient; ``log``: logarithmic colours (non-positive values left blank);
    ``streamlines``: streamlines of (vx, vy) on top; ``cmap``: default
    ``viridis``, and for the signed fields (``SIGNED_FIELDS``: omega, half_vorticity) ``RdBu_r``
    with limits symmetric about 0.
    """
    from matplotlib.colors import LogNorm, Normalize
    da = _plane(field_array(ds, field), time)
    ax = _axes(ax)
    values = np.ma.masked_invalid(da.values)
    norm = None
    if field in SIGNED_FIELDS and not log and values.count():
        cmap = cmap or "RdBu_r"
        limit = float(np.abs(values).max()) or 1.0
        norm = Normalize(vmin=-limit, vmax=limit)
    cmap = cmap or "viridis"
    if log:
        values = np.ma.masked_less_equal(values, 0.0)
        if values.count() == 0:
            raise ParameterError(f"log=True needs positive values, but {field!r} has none")
        norm = LogNorm(vmin=values.min(), vmax=values.max())
    mesh = ax.pcolormesh(_edges(da["x"].values), _edges(da["y"].values), values,
                         cmap=cmap, norm=norm, shading="flat")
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
    vx, vy = (_plane(ds[name], time) for name in ("vx", "vy"))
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
    da = _plane(field_array(ds, field), time)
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
    ax.set_xlabel(along)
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
    mask = _mask(ds)
    x, y = ds["x"].values, ds["y"].values
    xe, ye = _edges(x), _edges(y)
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
    """Save ``fig`` (a Figure or an Axes) with a tight bounding box; parent dirs made."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig = getattr(fig, "figure", fig)
    fig.savefig(path, bbox_inches="tight", dpi=120)
    return path


def _one_case(ds: xr.Dataset) -> tuple[xr.Dataset, list[str]]:
    """The last snapshot and the first case of every swept dimension, and what was picked."""
    notes = []
    if "time" in ds.dims:
        notes.append(f"last of {ds.sizes['time']} snapshots")
        ds = ds.isel(time=-1)
    for dim in [d for d in ds.dims if d not in GRID_DIMS]:
        notes.append(f"first of {ds.sizes[dim]} values of {dim}")
        ds = ds.isel({dim: 0})
    return ds, notes


def plot_file(path, field: str | None = None, out=None, streamlines: bool = False) -> Path:
    """Map of ``field`` (default: J if present, else speed) from a result file
    to a PNG (default: the same name, .png).

    Transients show the last snapshot and sweeps their first case; the title
    says which.  Returns the path written.
    """
    from matplotlib.figure import Figure
    path = Path(path)
    out = path.with_suffix(".png") if out is None else Path(out)
    _check_image_path(out)
    if not path.is_file():
        what = "is a directory" if path.is_dir() else "does not exist"
        raise ParameterError(f"result file {str(path)!r} {what}")
    try:
        with xr.open_dataset(path) as opened:
            ds = opened.load()
    except (OSError, ValueError) as exc:
        raise ParameterError(f"cannot read {str(path)!r} as a netCDF result: {exc}") from None
    if "mask" not in ds or not set(GRID_DIMS) <= set(ds["mask"].dims):
        names = ", ".join(map(str, ds.data_vars)) or "none"
        raise ParameterError(f"{str(path)!r} is not a fipymodel result: it has no 'mask' "
                             f"variable on (y, x) (its variables: {names})")
    ds, notes = _one_case(ds)
    if field is None:
        field = "J" if "J" in ds else "speed"
    fig = Figure(figsize=(6.4, 5.4))
    ax = field_map(ds, field, ax=fig.add_subplot(), streamlines=streamlines)
    if notes:
        ax.set_title(f"{ax.get_title()}\n({'; '.join(notes)})")
    return save(fig, out)


def _check_image_path(out: Path) -> None:
    """An image file name (not a directory) whose extension matplotlib can write."""
    from matplotlib.backend_bases import FigureCanvasBase
    formats = sorted(FigureCanvasBase.get_supported_filetypes())
    if out.is_dir() or out.suffix.lstrip(".").lower() not in formats:
        why = "it is a directory" if out.is_dir() else f"extension {out.suffix or '(none)'}"
        raise ParameterError(f"cannot write an image to {str(out)!r} ({why}); give a file name "
                             f"ending in one of {', '.join('.' + f for f in formats)}")
