"""Choosing what to draw or export: a result file, one case, one time, one field.

A result holds grid fields on ``("y", "x")``, optionally a ``time``
dimension (a transient) and leading case dimensions (a study from
:func:`fipymodel.sweep`: one per product axis, one ``zip`` dimension for zipped
lists, whose parameters are coordinates along it).  :func:`select_case` is the
one selection rule that plots, animations, VTK export and the command line
share::

    one = select_case(study, {"lam": 0.2})               # nearest lam, by value
    late = select_case(transient, time=105.0)            # nearest snapshot
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from fipymodel.scenes.parameters import ParameterError

__all__ = ["GRID_DIMS", "DERIVED", "case_dims", "cell_edges", "default_field", "describe_cases",
           "field_array", "field_names", "field_plane", "grid_fields", "medium_mask",
           "nearest_index", "read_result", "select_case"]

GRID_DIMS = ("y", "x")
#: derived fields: name -> (long name, function of the Dataset)
DERIVED = {
    "speed": ("speed |v|", lambda ds: np.hypot(ds["vx"], ds["vy"])),
    "|vx|": ("|horizontal velocity|", lambda ds: abs(ds["vx"])),
    "|vy|": ("|vertical velocity|", lambda ds: abs(ds["vy"])),
}


def grid_fields(ds: xr.Dataset) -> list[str]:
    """Data variables on the grid (dims include y and x), ``mask`` excluded."""
    return [str(v) for v in ds.data_vars
            if v != "mask" and set(GRID_DIMS) <= set(ds[v].dims)]


def case_dims(ds: xr.Dataset) -> list[str]:
    """The case dimensions of a study: the grid fields' dims other than time, y and x."""
    dims = [d for v in grid_fields(ds) for d in ds[v].dims if d not in (*GRID_DIMS, "time")]
    return list(dict.fromkeys(map(str, dims)))


def default_field(ds: xr.Dataset) -> str:
    """The field drawn when none is named: J if the result has it, else speed."""
    return "J" if "J" in ds else "speed"


def field_names(ds: xr.Dataset) -> list[str]:
    """The fields that can be plotted: gridded variables and derived ones."""
    names = grid_fields(ds)
    if "vx" in names and "vy" in names:
        names += list(DERIVED)
    return names


def field_array(ds: xr.Dataset, field: str) -> xr.DataArray:
    """The field as a DataArray with ``long_name`` and ``units``, or ParameterError."""
    available = field_names(ds)
    if not available:
        raise ParameterError(f"this result holds no field to draw or export (no data variable "
                             f"on (y, x) besides the mask; its variables: "
                             f"{', '.join(map(str, ds.data_vars)) or 'none'})")
    if field not in available:
        raise ParameterError(f"field {field!r} is not in this dataset; "
                             f"available: {', '.join(available)}")
    if field in DERIVED:
        long_name, compute = DERIVED[field]
        da = compute(ds)
        da.attrs = {"long_name": long_name, "units": ds["vx"].attrs.get("units", "1")}
        return da.rename(field)
    return ds[field]


def field_plane(da: xr.DataArray, time=None) -> xr.DataArray:
    """One (y, x) plane: the snapshot nearest ``time`` (default: the last)."""
    if "time" in da.dims:
        da = da.isel(time=-1 if time is None else nearest_index(da["time"].values, time, "time"))
    elif time is not None:
        raise ParameterError(f"time={time!r} given, but the dataset has no time dimension "
                             "(a steady result)")
    extra = [d for d in da.dims if d not in GRID_DIMS]
    if extra:
        raise ParameterError(
            f"{da.name!r} has the extra dimensions {extra}: select one case first, "
            f"e.g. ds.isel({extra[0]}=0) or select_case(ds, {{{extra[0]!r}: ...}})")
    return da.transpose(*GRID_DIMS)


def medium_mask(ds: xr.Dataset) -> np.ndarray:
    """The (y, x) medium mask as booleans (the same for every time and case)."""
    mask = ds["mask"]
    return mask.isel({d: 0 for d in mask.dims if d not in GRID_DIMS}).transpose(
        *GRID_DIMS).values.astype(bool)


def cell_edges(centres: np.ndarray) -> np.ndarray:
    """Cell edges of a uniform grid from its cell centres (at least 2: the spacing)."""
    if np.size(centres) < 2:
        raise ParameterError(f"a result needs at least 2 cells in x and in y to give its cell "
                             f"size; this one has {np.size(centres)} along one of them")
    h = centres[1] - centres[0]
    return np.concatenate([[centres[0] - h / 2], centres + h / 2])


def _values(coord: xr.DataArray) -> str:
    return ", ".join(f"{v:.6g}" if isinstance(v, float) else str(v) for v in coord.values.tolist())


def describe_cases(ds: xr.Dataset) -> str:
    """The case dimensions and their values, e.g. ``lam = 0.1, 0.2; zip = 0, 1 (eta0 = 1, 2)``."""
    parts = []
    for dim in case_dims(ds):
        along = [f"{name} = {_values(c)}" for name, c in ds.coords.items()
                 if c.dims == (dim,) and name != dim]
        values = _values(ds[dim]) if dim in ds.coords else f"0 .. {ds.sizes[dim] - 1}"
        parts.append(f"{dim} = {values}" + (f" ({'; '.join(along)})" if along else ""))
    return "; ".join(parts)


def nearest_index(values: np.ndarray, value, name: str) -> int:
    """Index of ``value`` in the 1-D coordinate ``values`` (called ``name``).

    Floats: the nearest value, as long as ``value`` lies within the values'
    range widened by half the spacing at its ends (a single value must match
    to 1e-9 relative); integers, booleans and text: the equal value.  A text
    ``value`` (from the command line) is read as the coordinate's type.
    """
    values = np.asarray(values)
    shown = _values(xr.DataArray(values))
    try:
        value = _as_kind(value, values.dtype.kind)
    except ValueError:
        raise ParameterError(f"{name}={value!r} is not a value of {name}; "
                             f"allowed: {shown}") from None
    if values.dtype.kind == "f":
        distance = np.abs(values - value)
        i = int(np.argmin(distance))
        ends = np.sort(values)
        gaps = np.diff(ends)
        low = ends[0] - (gaps[0] / 2 if gaps.size else 1e-9 * max(1.0, abs(ends[0])))
        high = ends[-1] + (gaps[-1] / 2 if gaps.size else 1e-9 * max(1.0, abs(ends[-1])))
        if np.isfinite(value) and low <= value <= high:
            return i
    else:
        found = np.flatnonzero(values == value)
        if found.size:
            return int(found[0])
    raise ParameterError(f"{name}={value!r} is not a value of {name}; allowed: {shown}"
                         + (" (the nearest is taken within their range)"
                            if values.dtype.kind == "f" else ""))


def _as_kind(value, kind: str):
    """``value`` as a number, boolean or text to compare with a coordinate of dtype ``kind``."""
    if kind == "b" and isinstance(value, str):
        if value.strip().lower() not in ("true", "false", "1", "0"):
            raise ValueError(value)
        return value.strip().lower() in ("true", "1")
    if kind in "iu":
        number = float(value)
        if not number.is_integer():
            raise ValueError(value)
        return int(number)
    if kind == "f":
        return float(value)
    return str(value)


def select_case(ds: xr.Dataset, sel: dict | None = None, time=None) -> xr.Dataset:
    """One case of a study and, if ``time`` is given, one snapshot of a transient.

    ``sel`` maps case dimensions (or coordinates along one, such as a zipped
    parameter) to values, matched by :func:`nearest_index`; every case
    dimension must be chosen.  ``time``: the nearest snapshot (a steady
    result has none); without it the ``time`` dimension stays.  A case that
    failed in its study is refused with its error message.  Bad names or
    values raise :class:`ParameterError` naming the dimensions and values.
    """
    sel = dict(sel or {})
    dims = case_dims(ds)
    index: dict[str, tuple[int, str]] = {}
    for name, value in sel.items():
        coord = ds.coords.get(name)
        if coord is None or coord.ndim != 1 or coord.dims[0] not in dims:
            raise ParameterError(f"sel: {name!r} is not a case dimension of this result; "
                                 f"its cases: {describe_cases(ds) or 'none (a single case)'}")
        dim = str(coord.dims[0])
        i = nearest_index(coord.values, value, name)
        if dim in index and index[dim][0] != i:
            raise ParameterError(f"sel: {index[dim][1]} and {name}={coord.values[i].item()!r} "
                                 f"choose different cases along {dim!r}; give one of them")
        index[dim] = (i, f"{name}={coord.values[i].item()!r}")
    missing = [d for d in dims if d not in index]
    if missing:
        raise ParameterError(f"this result holds {int(np.prod([ds.sizes[d] for d in dims]))} "
                             f"cases ({describe_cases(ds)}); choose one with sel= (on the "
                             f"command line --sel NAME=VALUE) for {', '.join(missing)}")
    ds = ds.isel({dim: i for dim, (i, _) in index.items()})
    if "error" in ds and ds["error"].ndim == 0 and str(ds["error"].item()):
        where = ", ".join(text for _, text in index.values())
        raise ParameterError(f"the case {where} failed in its study: "
                             f"{str(ds['error'].item()).splitlines()[0]}")
    if time is not None:
        if "time" not in ds.dims:
            raise ParameterError(f"time={time!r} given, but the dataset has no time dimension "
                                 "(a steady result)")
        ds = ds.isel(time=nearest_index(ds["time"].values, time, "time"))
    return ds


def read_result(path) -> xr.Dataset:
    """A result file read into memory, or ParameterError saying why it is not one
    (its format is checked by :func:`fipymodel.open_result`)."""
    from fipymodel.output.provenance import open_result
    path = Path(path)
    if not path.is_file():
        what = "is a directory" if path.is_dir() else "does not exist"
        raise ParameterError(f"result file {str(path)!r} {what}")
    try:
        with xr.open_dataset(path) as raw:
            names = ", ".join(map(str, raw.data_vars)) or "none"
            gridded = "mask" in raw and set(GRID_DIMS) <= set(raw["mask"].dims)
            sizes = dict(raw.sizes)
    except (OSError, ValueError) as exc:
        raise ParameterError(f"cannot read {str(path)!r} as a netCDF result: {exc}") from None
    if not gridded:
        raise ParameterError(f"{str(path)!r} is not a fipymodel result: it has no 'mask' "
                             f"variable on (y, x) (its variables: {names})")
    if min(sizes[d] for d in GRID_DIMS) < 2:
        raise ParameterError(f"{str(path)!r} has {sizes['x']} cell(s) in x and {sizes['y']} "
                             "in y: a result needs at least 2 cells in x and in y (a cut "
                             "result? keep at least 2 columns and rows)")
    with open_result(path) as opened:
        return opened.load()
