"""Names a study may sweep: parameters, user parameters and declared fields' own
parameters (``c.D``), never a grid parameter, and no name a study dataset already holds
(fields, coordinates, face dimensions, study variables) or that netCDF cannot take;
checked before anything is solved."""

from __future__ import annotations

import functools
import re

from fipymodel.output.derived import HEADLINE
from fipymodel.scenes.fields import field_parameter
from fipymodel.scenes.parameters import PARAMETERS, ParameterError
from fipymodel.scenes.scene import Scene

__all__ = ["GRID_PARAMETERS", "STATS", "check_axis", "check_names"]

#: parameters a sweep cannot vary: they change the grid or the time axis
GRID_PARAMETERS = ("n", "H", "L", "L0", "H1", "wall_angle", "shape", "mask", "transient", "domain",
                   "snapshots")
#: per-case numbers kept as variables along the sweep dimensions (when the cases have them)
STATS = ("converged", "iterations", "wall_time_s", "residual_momentum", "residual_continuity",
         "residual_microinertia", *HEADLINE)


def _is_field_parameter(scene: Scene, name: str) -> bool:
    """Whether ``name`` is a declared field's own parameter (``c.D``: a netCDF name too)."""
    dotted = field_parameter(name)
    return bool(dotted) and any(d.name == dotted[0] and dotted[1] in d.own for d in scene.fields)


def check_axis(scene: Scene, name: str, values) -> None:
    """Refuse what cannot be swept; warn about repeated values."""
    if name in GRID_PARAMETERS or (name == "t_end" and scene.transient):
        raise ParameterError(f"cannot sweep {name!r}: it changes the grid or the time axis, so "
                             "the cases do not share dimensions; set it in the scene and run "
                             "separate sweeps")
    if name not in PARAMETERS and name not in scene.user and not _is_field_parameter(scene, name):
        raise ParameterError(f"unknown parameter {name!r} (not sweepable); sweepable: "
                             f"{', '.join(sorted(set(PARAMETERS) - set(GRID_PARAMETERS)))}"
                             + (f"; user parameters: {', '.join(scene.user)}" if scene.user else
                                "; a law's own parameter must first be declared in the scene's "
                                "user_parameters ([parameters] in a study file's scene)"))
    if isinstance(values, (str, bytes, dict)) or not hasattr(values, "__len__"):
        raise ParameterError(f"sweep axis {name}={values!r} must be a list of values")
    if len(values) == 0:
        raise ParameterError(f"axis {name!r} has no values")


#: a name every netCDF library and ``--sel NAME=VALUE`` take
_NETCDF_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,255}\Z")
#: prefixes of the boundary-face variables and coordinates, and of per-case timings
#: and residuals (study variables)
_RESERVED_PREFIXES = {"inlet_": "the inlet-face variables", "outlet_": "the outlet-face variables",
                      "wall_": "the wall-face variables", "time_": "the per-case timings",
                      "residual_": "the per-case residuals"}


@functools.lru_cache(maxsize=1)
def _result_names() -> dict:
    """Every name a study dataset may hold (not the parameters): name -> what it is."""
    from fipymodel.output.dataset import FIELD_META, FLOW_UNKNOWNS, RECORDS
    from fipymodel.output.derived import FACE_DIMS
    from fipymodel.output.selection import DERIVED, GRID_DIMS
    from fipymodel.scenes.scene import RESERVED_SYMBOLS
    names = {}
    names.update({n: "a field symbol of the laws" for n in RESERVED_SYMBOLS})
    names.update({n: "a field of every result" for n in (*FLOW_UNKNOWNS, *FIELD_META)})
    names.update({"J": "a field (microinertia)", "T": "a field (temperature rise)",
                  "omega": "a field (microrotation rate)",
                  "Phi": "a field (the energy balance's dissipation)"})
    names.update({n: "a derived field of plots" for n in DERIVED})
    names.update({n: "a grid coordinate" for n in GRID_DIMS})
    names.update({"time": "the time dimension of transient results",
                  **{n: "a face dimension" for n in FACE_DIMS}})
    names.update({n: "a per-snapshot record of transient results" for n, *_ in RECORDS})
    names.update({n: "a per-case variable of every study" for n in (*STATS, *HEADLINE)})
    names.update({"error": "a variable of every study (the failed cases' messages)",
                  "case_scene": "a variable of every study (each case's scene file)",
                  "mask": "the cell mask every result holds"})
    return names


def _clash(name: str) -> str | None:
    """What a study dataset already uses ``name`` for, or None."""
    found = _result_names().get(name)
    if found is not None:
        return found
    for prefix, what in _RESERVED_PREFIXES.items():
        if name.startswith(prefix):
            return f"a name of the form {prefix}* ({what})"
    return None


_ALLOWED_DIM = ("allowed: a netCDF name (a letter, then letters, digits or '_') that no field, "
                "coordinate, face dimension, study variable or parameter has, e.g. "
                "dim = \"pair\" in a study file's [zip] table or zip_dim=\"pair\"")


def check_names(scene: Scene, axes: dict, zipped: dict, zip_dim) -> None:
    """Refuse, before anything is solved, sweep names a study dataset cannot hold."""
    for name in [n for n in (*axes, *zipped) if n not in PARAMETERS]:    # user parameters
        what = _clash(name)
        if what is not None:
            raise ParameterError(f"cannot sweep {name!r}: it is also {what}, which a study "
                                 "dataset holds; rename the user parameter")
        if not (_NETCDF_NAME.match(name) or _is_field_parameter(scene, name)):
            raise ParameterError(f"cannot sweep {name!r}: not a netCDF name (a letter, then "
                                 "letters, digits or '_')")
    if not zipped:
        return
    if not isinstance(zip_dim, str):
        raise ParameterError(f"zip dimension {zip_dim!r} must be a name; {_ALLOWED_DIM}")
    what = _clash(zip_dim)
    if what is None and (zip_dim in PARAMETERS or zip_dim in scene.user
                         or zip_dim in ("name", "description", *GRID_PARAMETERS)):
        what = ("a zipped parameter (its values are a coordinate along the zip dimension)"
                if zip_dim in zipped else "a scene parameter (a result attribute)")
    if what is not None:
        raise ParameterError(f"zip dimension {zip_dim!r} ([zip] dim, zip_dim=) cannot be "
                             f"used: it is {what}; {_ALLOWED_DIM}")
    if not _NETCDF_NAME.match(zip_dim):
        raise ParameterError(f"zip dimension {zip_dim!r} ([zip] dim, zip_dim=) cannot be "
                             f"used: it is not a netCDF name; {_ALLOWED_DIM}")
