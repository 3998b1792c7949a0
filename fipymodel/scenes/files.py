"""Scene files (TOML): write a scene out, read it back, rebuild it from a result.

A scene file is ``name = value`` TOML with the parameter names of
``fipymodel parameters``; ``base = "paper"`` starts from a built-in scene, and
a ``[parameters]`` table declares the parameters a user law introduces::

    base = "paper"
    n = 100
    viscosity = "eta0 + (eta_star - eta0) * J**(-n_exp)"
    grinding = "literal"

    [parameters]
    n_exp = 2.0

Unknown keys, wrong types and out-of-range values raise
:class:`~fipymodel.parameter.ParameterError` naming the key, the value and
what is allowed; so do a file that is not UTF-8 text (a byte-order mark is
accepted), a directory, a netCDF file (a result: the message says how to
re-run it) and an empty file; study files are read the same way.
``scene_from_toml(path)`` reads a file, ``scene_from_toml(text=...)`` a
string.  Every result's attributes hold the full scene as this text
(attribute ``scene``; strings written as TOML basic strings, newlines and
control characters escaped, so that every scene reads back equal), so
``scene_from_attrs(ds.attrs)`` re-runs exactly what made any result made
without Python callables (it refuses, naming them, one made with any, and
attributes of a file that is not a fipymodel result).
"""

from __future__ import annotations

import dataclasses
import math
import os
import pathlib

import numpy as np

from fipymodel.parameter import Parameter
from fipymodel.scenes.dimensional import check_consistent, nondimensional
from fipymodel.scenes.fields import field_parameter
from fipymodel.scenes.parameters import CALLABLE_OK, PARAMETERS, ParameterError
from fipymodel.scenes.scene import SCENES, USER_CALLABLE, Scene

try:
    import tomllib
except ModuleNotFoundError:          # Python 3.10
    import tomli as tomllib

__all__ = ["RENAMED_ATTRS", "scene_to_toml", "scene_from_toml", "scene_from_attrs",
           "scene_from_mapping", "scene_attribute", "study_from_toml"]

#: scene fields that are not parameters but belong in a scene file
_EXTRA = ("name", "description")
#: scene parameters stored under another attribute name, because a result has
#: a variable of the parameter's name (CF: no attribute may clash with a variable)
RENAMED_ATTRS = {"mask": "mask_parameter"}
#: the table of a scene file that declares user parameters
USER_TABLE = "parameters"
#: the table of a scene file that gives SI inputs (``scenes.dimensional``)
DIMENSIONAL_TABLE = "dimensional"
#: the table of declared fields, one sub-table per field (``scenes.fields``)
FIELDS_TABLE = "fields"
#: the result attribute holding the whole scene file
SCENE_ATTR = "scene"


#: TOML's short escapes in a basic string; any other control character is \uXXXX
_ESCAPES = {"\\": "\\\\", '"': '\\"', "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f",
            "\r": "\\r"}


def _toml_string(text: str) -> str:
    """``text`` as a TOML basic string that parses back to ``text`` (newlines, tabs and
    control characters escaped)."""
    def escaped(c: str) -> str:
        return _ESCAPES.get(c) or (f"\\u{ord(c):04x}" if ord(c) < 0x20 or ord(c) == 0x7f else c)
    return '"' + "".join(map(escaped, text)) + '"'


def _toml_key(name: str) -> str:
    """``name`` as a TOML key: bare when it can be, else a quoted string."""
    return name if name and all(c.isascii() and (c.isalnum() or c in "_-") for c in name) \
        else _toml_string(name)


def _toml_value(key, value) -> str:
    if callable(value):
        raise ParameterError(f"{key} is a user callable ({getattr(value, '__name__', 'user')}); "
                             "a scene file can only name built-in laws")
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(_toml_value(key, v) if isinstance(v, (tuple, list, str))
                               else repr(float(v)) for v in value) + "]"
    if isinstance(value, float) and not math.isfinite(value):
        raise ParameterError(f"{key}={value} is not finite")
    return repr(value)


def scene_to_toml(scene: Scene) -> str:
    """The whole scene as a scene file (every parameter written out)."""
    if scene.J_field is not None or scene.mask is not None:
        raise ParameterError("J_field and mask are Python callables; a scene file cannot hold them")
    lines = ["# fipymodel scene file: fipymodel run THIS_FILE.toml"]
    for key in _EXTRA + tuple(PARAMETERS):
        value = getattr(scene, key)
        if value is not None:                  # an optional parameter not given
            lines.append(f"{key} = {_toml_value(key, value)}")
    for table, pairs in ((USER_TABLE, scene.user_parameters),
                         (DIMENSIONAL_TABLE, scene.dimensional)):
        if pairs:
            lines.append(f"\n[{table}]")
            lines.extend(f"{_toml_key(name)} = {value!r}" for name, value in pairs)
    for declaration in scene.fields:
        table = declaration.table()
        own = table.pop("parameters", {})
        lines.append(f"\n[{FIELDS_TABLE}.{_toml_key(declaration.name)}]")
        lines.extend(f"{key} = {_toml_value(key, value)}" for key, value in table.items())
        if own:
            lines.append(f"[{FIELDS_TABLE}.{_toml_key(declaration.name)}.parameters]")
            lines.extend(f"{_toml_key(name)} = {value!r}" for name, value in own.items())
    return "\n".join(lines) + "\n"


def _changes_name(base: str, data: dict) -> str:
    """The name of a scene that changes the built-in ``base``: ``paper+lam=0.2`` (a list
    value by its key alone: ``paper+shape``); the grid's n is not part of it."""
    start, parts = SCENES[base], []
    for key, value in data.items():
        if key in _EXTRA or key == "n" or not hasattr(start, key) or getattr(start, key) == value:
            continue
        if isinstance(value, str):
            shown = value if len(value) <= 20 else None
        elif isinstance(value, (bool, int, float)):
            shown = _toml_value(key, value)
        else:                                      # a list (shape, snapshots): too long
            shown = None
        parts.append(key if shown is None else f"{key}={shown}")
    return base + ("+" + ",".join(parts) if parts else "")


def scene_from_mapping(data: dict) -> Scene:
    """A Scene from a parsed scene table (``base`` + parameter keys), validated.

    A table with ``base`` and changes but no ``name`` is not called after its base:
    it is named ``BASE+KEY=VALUE,...`` (``paper+lam=0.2``; :func:`scene_from_toml`
    names a file's scene after the file instead)."""
    data = dict(data)
    base = data.pop("base", None)
    if isinstance(base, str) and base in SCENES and "name" not in data:
        data["name"] = _changes_name(base, data)
    user = data.pop(USER_TABLE, None)
    dimensional = data.pop(DIMENSIONAL_TABLE, None)
    fields = data.pop(FIELDS_TABLE, None)
    dotted = {k: data.pop(k) for k in list(data) if field_parameter(k)}
    for table, value in ((USER_TABLE, user), (DIMENSIONAL_TABLE, dimensional),
                         (FIELDS_TABLE, fields)):
        if value is not None and not isinstance(value, dict):
            raise ParameterError(f"[{table}] must be a table of name = number lines, "
                                 f"got {value!r}")
    if base is not None and not (isinstance(base, str) and base in SCENES):
        raise ParameterError(f"base={base!r} is not a built-in scene; allowed: {', '.join(SCENES)}")
    start = SCENES[base] if base else Scene()
    declared = {**start.user, **(user or {})}
    for key in [k for k in data if k in declared]:      # an override of a user parameter
        declared[key] = data.pop(key)
    known = set(PARAMETERS) | set(_EXTRA)
    for key in data:
        if key not in known:
            raise ParameterError(f"unknown key {key!r} in the scene file; allowed keys: "
                                 f"base, {', '.join(sorted(known))}, a [{USER_TABLE}] table for "
                                 f"the parameters a user law introduces, a "
                                 f"[{DIMENSIONAL_TABLE}] table of SI inputs and "
                                 f"[{FIELDS_TABLE}.NAME] tables of declared fields")
    for key in _EXTRA:
        if key in data and not isinstance(data[key], str):
            raise ParameterError(f"{key}={data[key]!r} must be a string")
    if declared:
        data["user_parameters"] = tuple(declared.items())
    if dimensional is not None:
        derived = nondimensional(dimensional)
        check_consistent(dimensional, {**derived, **{k: v for k, v in data.items()
                                                     if k in derived}})
        data.update(derived, dimensional=tuple(dimensional.items()))
    if fields is not None:          # the file's declarations add to (or replace) the base's
        data["fields"] = {**{d.name: d for d in start.fields}, **fields}
    scene = dataclasses.replace(start, **data)
    return scene.replace(**dotted) if dotted else scene


#: the first bytes of a netCDF file (classic, 64-bit offset, CDF-5; netCDF-4 is HDF5)
_NETCDF_MAGIC = (b"CDF\x01", b"CDF\x02", b"CDF\x05", b"\x89HDF\r\n\x1a\n")


def _read_scene_file(path: pathlib.Path, what: str = "scene file") -> str:
    """The text of a scene or study file (UTF-8, a byte-order mark allowed), or
    ParameterError: a directory, a missing file, a netCDF file (a result, whose
    scene is its attribute 'scene'), text that is not UTF-8, NUL bytes."""
    if path.is_dir():
        raise ParameterError(f"{what} {str(path)!r} is a directory, not a TOML file")
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise ParameterError(f"{what} {str(path)!r} does not exist") from None
    except OSError as exc:
        raise ParameterError(f"cannot read {what} {str(path)!r}: {exc.strerror}") from None
    if data.startswith(_NETCDF_MAGIC):
        name = str(path)
        raise ParameterError(
            f"{what} {name!r} is a netCDF file (a fipymodel result?), not TOML: a result keeps "
            f"its scene file in its attribute 'scene'; re-run it in Python with "
            f"fm.solve(fm.scene_from_attrs(fm.open_result({name!r}).attrs)), or write that "
            f"attribute to a file: python -c \"import fipymodel as fm; "
            f"print(fm.open_result({name!r}).attrs['scene'])\" > scene.toml")
    try:
        text = data.decode("utf-8-sig").replace("\r\n", "\n").replace("\r", "\n")
    except UnicodeDecodeError as exc:
        raise ParameterError(f"{what} {str(path)!r} is not UTF-8 text (byte {exc.start}: "
                             f"{exc.object[exc.start:exc.start + 1]!r}); a {what} is TOML, "
                             "written in UTF-8") from None
    if "\0" in text:
        raise ParameterError(f"{what} {str(path)!r} holds NUL bytes: it is binary, not TOML text")
    return text


def scene_from_toml(path: str | os.PathLike | None = None, *, text: str | None = None,
                    overrides: dict | None = None) -> Scene:
    """A Scene from a scene file (``path``) or from TOML ``text``.

    ``overrides`` replace the file's values before the scene is built (so a
    file's n can be changed to a valid one).  A file or text with no key is
    refused: an empty file is more likely a failed write than a request for
    the defaults (write ``base = "paper"``).
    """
    if (path is None) == (text is None):
        raise ParameterError("scene_from_toml takes a file path or text=..., not both or neither")
    if text is not None and not isinstance(text, str):
        raise ParameterError(f"scene_from_toml(text=...) takes the TOML text as a str, got "
                             f"{type(text).__name__} {text!r:.60}; a file is given as the path")
    if path is not None and not isinstance(path, (str, os.PathLike)):
        raise ParameterError(f"scene_from_toml(path) takes a file path (str or os.PathLike), got "
                             f"{type(path).__name__} {path!r:.60}; TOML text is given as text=...")
    where = "<text>" if text is not None else repr(str(path))
    if text is None:
        text = _read_scene_file(pathlib.Path(path))
    if "\0" in text:
        raise ParameterError(f"scene file {where} holds NUL bytes: it is binary, not TOML text")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"scene file {where} is not valid TOML: {exc}") from None
    if not data:
        raise ParameterError(f"scene file {where} sets nothing (no key = value line); write "
                             'base = "paper" to run the default scene')
    if path is not None:
        data = {**_named_after_file(pathlib.Path(path), data), **data}
    return scene_from_mapping({**data, **(overrides or {})})


def _named_after_file(path: pathlib.Path, data: dict) -> dict:
    """``name`` (the file's stem) and ``description`` (what the file changes, from which
    base) for a scene file that gives neither; ``{}`` for those it gives."""
    out = {}
    if "name" not in data:
        out["name"] = path.stem
    if "description" not in data:
        base = data.get("base")
        if isinstance(base, str) and base in SCENES:
            changed = _changes_name(base, data).partition("+")[2]
            out["description"] = (f"scene file {path.name}: {base}"
                                  + (f" with {changed.replace(',', ', ')}" if changed else "")
                                  + f" ({SCENES[base].description})")
        else:
            out["description"] = f"scene file {path.name}"
    return out


def _unrestorable(attrs: dict) -> list[str]:
    """Attributes naming Python callables (``user:NAME``), which a result cannot hold."""
    names = ("mask", "J_field") + tuple(sorted(CALLABLE_OK))
    out = []
    for key in names:
        value = attrs.get(key, "none")
        if not isinstance(value, str):
            continue
        if value.startswith(USER_CALLABLE) or (key in ("mask", "J_field") and value != "none"):
            out.append(f"{key}={value}")
    return out


def scene_attribute(scene: Scene) -> str:
    """The ``scene`` attribute of a result: the scene file, or why there is none."""
    try:
        return scene_to_toml(scene)
    except ParameterError as exc:
        return f"{UNSTORABLE}{exc}"


#: start of a ``scene`` attribute that holds no scene file, and why
UNSTORABLE = "not storable: "


def scene_from_attrs(attrs: dict) -> Scene:
    """The Scene stored in a result's attributes (to re-run the result).

    Reads the scene file in the ``scene`` attribute (results of earlier
    versions: the parameter attributes).  Raises ParameterError naming what
    cannot be restored when the result was made with Python callables (a
    user mask, J_field, viscosity or grinding law): only their names are
    stored; and for attributes that are no fipymodel result's (neither
    ``scene`` nor ``fipymodel_version``, e.g. ``{}``), rather than return the
    default scene.
    """
    text = attrs.get(SCENE_ATTR)
    if isinstance(text, str) and not text.startswith(UNSTORABLE):
        return scene_from_toml(text=text)
    attrs = dict(attrs)
    for name, stored in RENAMED_ATTRS.items():
        if stored in attrs:
            attrs[name] = attrs.pop(stored)
    lost = _unrestorable(attrs)
    if lost:
        raise ParameterError(f"this result was made with Python callables that its attributes "
                             f"hold only by name: {', '.join(lost)}; rebuild the scene in Python "
                             "with the same functions (fm.Scene(..., mask=..., viscosity=...))")
    if SCENE_ATTR not in attrs and "fipymodel_version" not in attrs:
        shown = ", ".join(map(str, list(attrs)[:8])) or "none"
        raise ParameterError(f"these attributes have no {SCENE_ATTR!r} (nor fipymodel_version): "
                             f"not those of a fipymodel result (its attributes: {shown}); a "
                             "result of fipymodel run, study or fm.solve keeps its scene in "
                             f"the attribute {SCENE_ATTR!r}")
    data = {}
    for key in _EXTRA + tuple(PARAMETERS):
        if key not in attrs:
            continue
        try:
            data[key] = _from_attr(PARAMETERS.get(key), attrs[key])
        except (TypeError, ValueError):
            raise ParameterError(f"attribute {key}={attrs[key]!r} of the result is not a valid "
                                 f"{key}") from None
    return scene_from_mapping(data)


def _from_attr(parameter: Parameter | None, value):
    """A result attribute back as a parameter value (netCDF holds bools as 0/1, no empty list)."""
    if parameter is not None and isinstance(value, str) and (parameter.optional
                                                             or parameter.is_vertices):
        return parameter.parse(value)
    if parameter is not None and parameter.is_floats:
        return () if isinstance(value, str) else tuple(float(v) for v in np.atleast_1d(value))
    if parameter is not None and parameter.kind is bool:
        return bool(int(value))
    if parameter is not None and parameter.kind is int:
        return int(value)
    return value.item() if isinstance(value, np.generic) else value


def study_from_toml(path):
    """(base scene, product axes, zipped lists, zip dimension name) of a study file:
    a [scene] table (a scene file), [sweep] product axes and/or [zip] equal-length lists.
    The file is read as a scene file is (UTF-8, a byte-order mark accepted; a directory,
    binary bytes or a netCDF file refused by name)."""
    text = _read_scene_file(pathlib.Path(path), "study file")
    path = str(path)
    try:
        spec = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"study file {path!r} is not valid TOML: {exc}") from None
    unknown = set(spec) - {"scene", "sweep", "zip"}
    if unknown or not ({"sweep", "zip"} & set(spec)):
        raise ParameterError(f"a study file has a [scene] table and a [sweep] table of "
                             f"parameter = [values] (Cartesian product) and/or a [zip] table of "
                             f"equal-length lists; found {sorted(spec)}")
    for table in ("scene", "sweep", "zip"):
        if not isinstance(spec.get(table, {}), dict):
            raise ParameterError(f"{table} = {spec[table]!r} in {path!r} must be a [{table}] "
                                 "table of name = value lines")
    zipped = dict(spec.get("zip", {}))
    zip_dim = zipped.pop("dim", "zip")
    if not isinstance(zip_dim, str) or not zip_dim:
        raise ParameterError(f"[zip] dim = {zip_dim!r} must be a name, e.g. dim = \"pair\"")
    return scene_from_mapping(spec.get("scene", {})), spec.get("sweep", {}), zipped, zip_dim
