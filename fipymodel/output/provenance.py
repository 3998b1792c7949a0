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

import xarray as xr

__all__ = ["FORMAT_VERSION", "FORMAT_HISTORY", "REFERENCES", "global_attrs", "call_history",
           "command_line", "open_result", "without_coordinate_fill"]

#: the layout of result files this fipymodel writes
FORMAT_VERSION = 2
#: what each format version changed
FORMAT_HISTORY = {
    1: "before format versions: fields, mask and attributes; no face variables",
    2: "face variables (inlet_flux, outlet_flux, wall_p, wall_traction_*, ...) for fm.outlet, "
       "fm.wall and fm.balance; CF global attributes; the scene parameter 'mask' stored as "
       "'mask_parameter'",
}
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
            "references": REFERENCES, "Conventions": "CF-1.8",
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
    missing); a ``time`` coordinate gets ``axis = T`` and ``standard_name = time``."""
    for name in ds.coords:
        ds[name].encoding["_FillValue"] = None
    if "time" in ds.coords:
        ds["time"].attrs.update(axis="T", standard_name="time")
    return ds
