"""Where a result comes from: the CF global attributes and the file format version.

Every Dataset (a run or a study) carries ``title``, ``history`` (the call or
command line that made it, after its UTC time stamp), ``date_created`` (ISO
8601), ``source`` (fipymodel's and FiPy's versions), ``references`` (the
paper's DOI and the specification), ``Conventions`` and
``format_version``: the layout of fipymodel's results, raised whenever a
variable is renamed or removed (:func:`fipymodel.open_result` reads older
versions it knows and refuses newer ones by name).
"""

from __future__ import annotations

import datetime
import sys

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import xarray as xr

__all__ = ["FORMAT_VERSION", "FORMAT_HISTORY", "REFERENCES", "CONVENTIONS", "global_attrs",
           "call_history", "command_line", "open_result", "without_coordinate_fill",
           "text_as_chars", "short_long_names"]

#: the layout of result files this fipymodel writes
FORMAT_VERSION = 3
#: what each format version changed
FORMAT_HISTORY = {
    1: "before format versions: fields, mask and attributes; no face variables",
    2: "face variables (inlet_flux, outlet_flux, wall_p, wall_traction_*, ...) for fm.outlet, "
       "fm.wall and fm.balance; CF global attributes; the scene parameter 'mask' stored as "
       "'mask_parameter'",
    3: "checked with a CF checker (compliance-checker, CF-1.8): no axis on x, y, time (a "
       "lab-frame, non-dimensional grid claims no Earth axes; time is non-dimensional, no "
       "standard_name 'time'); text variables as char arrays; long long_names moved to "
       "'description'; the scene parameters also as 0-d variables; a study's converged "
       "bool and iterations int (-1: failed case), its geometry variables not repeated "
       "along the sweep dimensions; a dimensional scene's scales (scale_*_* attributes)",
}
#: the CF version every result claims (and passes: tests/test_cf_checker.py)
CONVENTIONS = "CF-1.8"
REFERENCES = ("M. Fomicheva, E. N. Vilchevskaya, N. Bessonov, W. H. Mueller, Continuum Mech. "
              "Thermodyn. 33:1347-1362 (2021), doi:10.1007/s00161-021-00973-w; the model as "
              "implemented: MODEL.md (fipymodel's specification)")


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def command_line() -> str:
    """This process's command line (``fipymodel run paper --n 50``)."""
    prog = "fipymodel" if sys.argv and sys.argv[0].endswith("fipymodel") else sys.argv[0]
    return " ".join([prog, *sys.argv[1:]])


def call_history(scene, function: str = "fipymodel.solve", extra: str = "") -> str:
    """A call that re-makes the result: the built-in scene and the values changed
    from it (or the Scene's values changed from the defaults), then ``extra``
    arguments (a sweep's axes)."""
    from fipymodel.scenes.scene import SCENES, Scene
    base = SCENES.get(scene.name)
    reference = (base if base is not None else Scene()).parameters()
    changed = {k: v for k, v in scene.parameters().items()
               if k not in ("name", "description") and reference.get(k) != v}
    args = ", ".join(f"{k}={v!r}" for k, v in changed.items())
    made = (f"fipymodel.scene({scene.name!r}{', ' + args if args else ''})" if base is not None
            else f"fipymodel.Scene({args})")
    return f"{function}({made}{', ' + extra if extra else ''})"


def global_attrs(title: str, history: str) -> dict:
    """The CF global attributes of a new result (``history``: what made it)."""
    import fipy
    from fipymodel.version import __version__
    created = _now()
    return {"title": title, "history": f"{created} {history}", "date_created": created,
            "source": f"fipymodel {__version__} (FiPy {fipy.__version__})",
            "references": REFERENCES, "Conventions": CONVENTIONS,
            "format_version": FORMAT_VERSION,
            "fipymodel_version": __version__, "fipy_version": fipy.__version__}


def open_result(path) -> xr.Dataset:
    """A result file (run or study) written by any fipymodel, with its format checked.

    A file without ``format_version`` is format 1 (older fipymodel): read, and
    marked ``format_version = 1`` (what it lacks: ``FORMAT_HISTORY``); a newer
    format than this fipymodel knows, a format_version that is not a whole
    number, or a netCDF file that no fipymodel wrote, is refused by name
    (ParameterError).  Use it as ``xr.open_dataset``
    (``with fm.open_result(path) as ds: ...``).
    """
    import xarray as xr
    from fipymodel.parameter import ParameterError
    ds = xr.open_dataset(path)
    if "fipymodel_version" not in ds.attrs:
        ds.close()
        raise ParameterError(f"{str(path)!r} is not a fipymodel result (no attribute "
                             "fipymodel_version); write results with fipymodel run/study or "
                             "fm.solve(...).to_netcdf(path)")
    try:
        version = int(ds.attrs.get("format_version", 1))
    except (TypeError, ValueError):
        ds.close()
        raise ParameterError(f"{str(path)!r} has format_version "
                             f"{ds.attrs['format_version']!r}, not a whole number: fipymodel "
                             "writes 1, 2, ...; the file was changed after it was written, or "
                             "not written by fipymodel") from None
    if version > FORMAT_VERSION:
        ds.close()
        raise ParameterError(f"{str(path)!r} has format_version {version}, written by a newer "
                             f"fipymodel ({ds.attrs['fipymodel_version']}); this fipymodel "
                             f"({_own_version()}) reads "
                             f"format_version <= {FORMAT_VERSION}: upgrade fipymodel")
    ds.attrs["format_version"] = version
    return ds


def _own_version() -> str:
    from fipymodel.version import __version__
    return __version__


def without_coordinate_fill(ds: xr.Dataset) -> xr.Dataset:
    """No ``_FillValue`` on the coordinates when written (CF: coordinates are never
    missing); text variables written as char arrays (:func:`text_as_chars`), long
    long_names shortened (:func:`short_long_names`).

    No coordinate claims a CF axis: ``x`` and ``y`` are positions in the
    crusher's vertical plane (``y`` is height), not Earth axes (CF: axis X/Y is a
    horizontal grid that needs latitude and longitude), and ``time`` is
    non-dimensional (units ``1``: CF's time axis needs units of time since an
    epoch), so ``time`` has no ``standard_name`` and no ``axis``.
    """
    for name in ds.coords:
        ds[name].encoding["_FillValue"] = None
        if ds[name].attrs.get("axis") in ("X", "Y", "T"):
            del ds[name].attrs["axis"]
        if name == "time" and ds[name].attrs.get("standard_name") == "time":
            del ds[name].attrs["standard_name"]
    text_as_chars(ds)
    short_long_names(ds)
    return ds


def text_as_chars(ds: xr.Dataset) -> xr.Dataset:
    """Every text variable written as a netCDF char array (``dtype S1``, UTF-8, with a
    ``string<N>`` dimension) instead of a variable-length string, which CF-1.8 does
    not allow (xarray reads it back as text)."""
    for name, var in ds.variables.items():
        if var.dtype.kind in ("U", "S", "O") and (var.dtype.kind != "O" or all(
                isinstance(v, str) for v in np.asarray(var.values).ravel().tolist())):
            var.encoding.update(dtype="S1")
            var.encoding.pop("_FillValue", None)
    return ds


#: the longest long_name kept whole; a longer one goes to ``description``
LONG_NAME_MAX = 60


def short_long_names(ds: xr.Dataset) -> xr.Dataset:
    """A long_name that is a sentence (an explanation in parentheses, after a colon
    or a semicolon, or longer than LONG_NAME_MAX characters) is cut to its name
    (:func:`short_name`) and the whole sentence goes to a ``description``
    attribute (one already there is kept)."""
    for var in ds.variables.values():
        long_name = var.attrs.get("long_name")
        if isinstance(long_name, str):
            short = short_name(long_name)
            if short != long_name:
                var.attrs["long_name"] = short
                var.attrs.setdefault("description", long_name)
    return ds


def short_name(text: str) -> str:
    """The name part of a descriptive sentence: the text before `` (``, ``: `` or
    ``; ``; if still longer than LONG_NAME_MAX, before ``, ``; then cut at a word."""
    short = text
    for mark in (" (", ": ", "; "):
        short = short.split(mark, 1)[0].strip() or short
    if len(short) > LONG_NAME_MAX:
        short = short.split(", ", 1)[0].strip() or short
    if len(short) > LONG_NAME_MAX:
        short = short[:LONG_NAME_MAX].rsplit(" ", 1)[0]
    return short
