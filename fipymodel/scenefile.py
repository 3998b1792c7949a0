"""Scene files (TOML): write a scene out, read it back, rebuild it from a result.

A scene file is flat ``name = value`` TOML with the parameter names of
``fipymodel parameters``; ``base = "paper"`` starts from a built-in scene::

    base = "paper"
    n = 100
    lam = 0.2
    grinding = "literal"

Unknown keys, wrong types and out-of-range values raise
:class:`~fipymodel.parameters.ParameterError` naming the key, the value and
what is allowed.  Every result's attributes hold the full scene, so
``scene_from_attrs(ds.attrs)`` re-runs any result.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib

import numpy as np

from .parameters import PARAMETERS, ParameterError
from .scene import SCENES, Scene

try:
    import tomllib
except ModuleNotFoundError:          # Python 3.10
    import tomli as tomllib

__all__ = ["scene_to_toml", "scene_from_toml", "scene_from_attrs"]

_EXTRA = ("name", "description", "snapshots")


def _toml_value(key, value) -> str:
    if callable(value):
        raise ParameterError(f"{key} is a user callable ({getattr(value, '__name__', 'user')}); "
                             "a scene file can only name built-in laws")
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(repr(float(v)) for v in value) + "]"
    if isinstance(value, float) and not math.isfinite(value):
        raise ParameterError(f"{key}={value} is not finite")
    return repr(value)


def scene_to_toml(scene: Scene) -> str:
    """The whole scene as a scene file (every parameter written out)."""
    if scene.J_field is not None or scene.mask is not None:
        raise ParameterError("J_field and mask are Python callables; a scene file cannot hold them")
    lines = ["# fipymodel scene file: fipymodel run THIS_FILE.toml"]
    for key in _EXTRA + tuple(PARAMETERS):
        lines.append(f"{key} = {_toml_value(key, getattr(scene, key))}")
    return "\n".join(lines) + "\n"


def _from_mapping(data: dict) -> Scene:
    data = dict(data)
    base = data.pop("base", None)
    if base is not None and base not in SCENES:
        raise ParameterError(f"base={base!r} is not a built-in scene; allowed: {', '.join(SCENES)}")
    known = set(PARAMETERS) | set(_EXTRA)
    for key in data:
        if key not in known:
            raise ParameterError(f"unknown key {key!r} in the scene file; allowed keys: "
                                 f"base, {', '.join(sorted(known))}")
    for key in ("name", "description"):
        if key in data and not isinstance(data[key], str):
            raise ParameterError(f"{key}={data[key]!r} must be a string")
    if "snapshots" in data:
        snaps = data["snapshots"]
        if not isinstance(snaps, (list, tuple)) or not all(isinstance(t, (int, float)) for t in snaps):
            raise ParameterError(f"snapshots={snaps!r} must be a list of times")
        data["snapshots"] = tuple(float(t) for t in snaps)
    start = SCENES[base] if base else Scene()
    return dataclasses.replace(start, **data)


def scene_from_toml(source) -> Scene:
    """A Scene from a scene file path or from TOML text (which contains '=')."""
    is_text = isinstance(source, str) and "=" in source
    path = None if is_text else pathlib.Path(source)
    text = str(source) if is_text else path.read_text()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"scene file {source if path else '<text>'} is not valid TOML: {exc}") from exc
    return _from_mapping(data)


def scene_from_attrs(attrs: dict) -> Scene:
    """The Scene stored in a result's attributes (to re-run the result)."""
    data = {}
    for key in _EXTRA + tuple(PARAMETERS):
        if key not in attrs:
            continue
        value = attrs[key]
        if key == "snapshots":
            value = () if isinstance(value, str) else tuple(float(v) for v in np.atleast_1d(value))
        elif key in PARAMETERS and PARAMETERS[key].kind is bool:
            value = bool(int(value))
        elif key in PARAMETERS and PARAMETERS[key].kind is int:
            value = int(value)
        elif isinstance(value, np.generic):
            value = value.item()
        data[key] = value
    return _from_mapping(data)
