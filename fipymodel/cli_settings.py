"""From command-line words to a scene and a selection: ``--set NAME=VALUE``, ``--n``,
a built-in scene's name or a scene file, and ``--sel NAME=VALUE``."""

from __future__ import annotations

import os

from fipymodel.scenes.fields import field_parameter
from fipymodel.scenes.parameters import PARAMETERS, ParameterError, parse_value
from fipymodel.scenes.scene import SCENES, scene as make_scene

__all__ = ["NOT_SETTABLE", "scene_from_args", "selection"]


def _set_once(changes: dict, sources: dict, name: str, value, source: str) -> None:
    """Record one change; the same name given twice with different values is refused."""
    if name in changes and changes[name] != value:
        raise ParameterError(f"{name} is given twice with different values: {sources[name]} "
                             f"and {source}; give it once")
    changes[name], sources[name] = value, source


#: Scene fields that are not parameters, and where each is given instead
NOT_SETTABLE = {
    "name": "a scene's name is given in a scene file (name = \"...\") or by --save-scene",
    "description": "a scene's description is given in a scene file",
    "J_field": "J_field is a Python callable: fm.Scene(..., J_field=lambda x, y: ...)",
    "mask": "mask is a Python callable: fm.Scene(..., mask=lambda x, y: ...)",
    "user_parameters": "a law's own parameters go in a scene file's [parameters] table, "
                       "then --set NAME=VALUE changes one",
    "dimensional": "SI inputs go in a scene file's [dimensional] table",
}


def _parsed(name: str, text: str):
    """A --set value: a scene parameter by its table entry, any other name as a
    number (a user parameter: the scene refuses it if it does not declare it)."""
    if name in NOT_SETTABLE:
        raise ParameterError(f"--set {name}={text}: {name} is not a parameter; "
                             f"{NOT_SETTABLE[name]}")
    if field_parameter(name):                 # a declared field's own parameter: c.D
        try:
            return float(text)
        except ValueError:
            raise ParameterError(f"--set {name}={text!r}: a field's parameter must be a "
                                 "number") from None
    if name in PARAMETERS or not name.isidentifier():
        return parse_value(name, text)
    try:
        return float(text)
    except ValueError:
        raise ParameterError(f"--set {name}={text!r}: a user parameter's value must be a "
                             "number (a parameter a law declares); if it is not declared, "
                             "the scene refuses the name") from None


def scene_from_args(args):
    """The scene the arguments name (a built-in or a scene file), with their changes."""
    changes, sources = {}, {}
    for item in args.set or []:
        if "=" not in item:
            raise ParameterError(f"--set {item!r} must look like NAME=VALUE")
        name, text = item.split("=", 1)
        name = name.strip()
        _set_once(changes, sources, name, _parsed(name, text.strip()), f"--set {item}")
    if args.n is not None:
        _set_once(changes, sources, "n", args.n, f"--n {args.n}")
    if args.scene in SCENES:
        return make_scene(args.scene, **changes)
    if args.scene.endswith(".toml") or os.path.exists(args.scene):
        from fipymodel.scenes.files import scene_from_toml
        return scene_from_toml(args.scene, overrides=changes)
    raise ParameterError(f"unknown scene {args.scene!r}: not a built-in scene "
                         f"({', '.join(SCENES)}) nor an existing scene file")


def selection(items) -> dict:
    """--sel NAME=VALUE items as {NAME: 'VALUE'} (select_case reads the value's type)."""
    sel, sources = {}, {}
    for item in items or []:
        if "=" not in item:
            raise ParameterError(f"--sel {item!r} must look like NAME=VALUE, e.g. --sel lam=0.2")
        name, text = item.split("=", 1)
        _set_once(sel, sources, name.strip(), text.strip(), f"--sel {item}")
    return sel
