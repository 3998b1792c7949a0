"""Declared fields: a scalar a scene adds, with its balance written as data.

A declared field c obeys (docs/model.md section 12)

    s dc/dt + div(c v) = div(Gamma grad c) + q          (s = 1 in a transient, 0 steady)

with ``source`` q and ``diffusivity`` Gamma as expression texts (the law
parser, never eval) in the model's fields, the other declared fields, the
scene's parameters, the field's own ``parameters`` and the coordinates x, y.
A :class:`FieldDeclaration` is pure data: it is what a scene file's
``[fields.c]`` table and ``fm.scene(..., fields={"c": {...}})`` hold, what a
result's ``scene`` attribute records, and what
``balances.transport.TransportBalance`` is built from.

Keys (all optional but none unknown): ``long_name``, ``units``, ``source``
(default "0"), ``diffusivity`` (absent: no diffusion term), ``transport``
(default true: div(c v) with the flow's face fluxes), ``scheme`` ("upwind", or "tvd":
a van Leer deferred correction as for J),
``inlet`` (an expression, default "0", or "zero-gradient"), ``walls``
("zero-flux", default, or an expression: a fixed value), ``initial`` (for
transients, default "0"), ``bounds`` ([low, high]: judged and reported, never
clipped), ``parameters`` (a table name -> number; ``--set c.D=0.02`` changes
one), ``equation`` (the balance as one text, ``"dt(c) + div(c*v) =
div(D*grad(c)) + q"``, read into ``source``, ``diffusivity`` and ``transport``
by ``scenes/equation.py``; it replaces those three keys).
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass, field, replace

from fipymodel.parameter import ParameterError, is_finite_number, named_numbers
from fipymodel.parameter_tables.balances import SCHEMES
from fipymodel.scenes.equation import parse_equation

__all__ = ["DECLARATION_KEYS", "FieldDeclaration", "RESERVED_NAMES", "declared_fields",
           "field_parameter"]

#: the keys of a field's table, with their defaults
DECLARATION_KEYS = {"long_name": None, "units": "1", "source": "0", "diffusivity": None,
                    "transport": True, "scheme": "upwind", "inlet": "0", "walls": "zero-flux",
                    "initial": "0", "bounds": None, "parameters": (), "equation": None}
#: the keys an ``equation`` replaces
EQUATION_PARTS = ("source", "diffusivity", "transport")
#: names a declared field may not take: the model's fields and coordinates, the
#: balances and their residuals, and the functions and constants of the laws
RESERVED_NAMES = frozenset({
    "vx", "vy", "p", "J", "T", "omega", "x", "y", "t", "flux", "mask", "eta", "Phi",
    "half_vorticity", "flow", "momentum", "continuity", "microinertia", "spin", "energy",
    "pi", "exp", "log", "sqrt", "sin", "cos", "tan", "sinh", "cosh", "tanh", "Abs", "abs",
    "Max", "max", "Min", "min", "Heaviside", "others", "max_iterations", "growth_limit"})


@dataclass(frozen=True)
class FieldDeclaration:
    """One declared field and its balance (see the module docstring)."""

    name: str
    long_name: str | None = None
    units: str = "1"
    source: str = "0"
    diffusivity: str | None = None
    transport: bool = True
    scheme: str = "upwind"
    inlet: str = "0"
    walls: str = "zero-flux"
    initial: str = "0"
    bounds: tuple[float, float] | None = None
    parameters: tuple[tuple[str, float], ...] = field(default=())
    equation: str | None = None

    @property
    def label(self) -> str:
        return self.long_name or f"declared field {self.name}"

    @property
    def own(self) -> dict[str, float]:
        """The field's own parameters by their short names."""
        return dict(self.parameters)

    def table(self) -> dict:
        """The declaration as a scene file's ``[fields.NAME]`` table (defaults left out)."""
        out = {}
        for key, default in DECLARATION_KEYS.items():
            if self.equation is not None and key in EQUATION_PARTS:
                continue
            value = getattr(self, key)
            if value != default and value is not None:
                out[key] = dict(value) if key == "parameters" else (
                    list(value) if key == "bounds" else value)
        return out

    def with_parameter(self, short: str, value: float) -> "FieldDeclaration":
        """A copy with its own parameter ``short`` set to ``value``."""
        if short not in self.own:
            raise ParameterError(f"field {self.name!r} has no parameter {short!r}; its "
                                 f"parameters: {', '.join(self.own) or 'none'} (declare it in "
                                 f"[fields.{self.name}.parameters])")
        own = {**self.own, short: value}
        return replace(self, parameters=_checked_parameters(self.name, own))


def field_parameter(dotted: str) -> tuple[str, str] | None:
    """``("c", "D")`` for ``"c.D"``, None for a name without one dot."""
    parts = dotted.split(".")
    return (parts[0], parts[1]) if len(parts) == 2 and all(parts) else None


def declared_fields(value, *, taken=frozenset()) -> tuple[FieldDeclaration, ...]:
    """``value`` (a mapping name -> table or declaration, or declarations) checked and
    sorted by name; ``taken``: names (the scene's parameters) a field may not take."""
    if not value:
        return ()
    if isinstance(value, dict):
        items = list(value.items())
    else:
        try:
            items = [(d.name, d) for d in value]
        except (TypeError, AttributeError):
            raise ParameterError(f"fields={value!r:.80} must be a mapping name -> table, e.g. "
                                 "{'c': {'source': '1 - c'}}") from None
    out = {}
    for name, table in items:
        _check_name(name, taken)
        if isinstance(table, FieldDeclaration):
            declaration = replace(table, name=name)
        elif isinstance(table, dict):
            declaration = _from_table(name, table)
        else:
            raise ParameterError(f"field {name!r} must be declared by a table of keys "
                                 f"({', '.join(DECLARATION_KEYS)}), got {table!r:.60}")
        out[name] = _checked(declaration, taken)
    return tuple(out[name] for name in sorted(out))


def _check_name(name, taken) -> None:
    if not (isinstance(name, str) and name.isidentifier()) or name.startswith("_"):
        raise ParameterError(f"declared field name {name!r} must be a Python identifier not "
                             "starting with '_'")
    if name in RESERVED_NAMES or name in taken:
        what = "a scene parameter" if name in taken else "a field, function or balance"
        raise ParameterError(f"declared field name {name!r} clashes with {what} of that "
                             "name; choose another")


def _from_table(name: str, table: dict) -> FieldDeclaration:
    unknown = sorted(set(table) - set(DECLARATION_KEYS))
    if unknown:
        raise ParameterError(f"field {name!r}: unknown key {unknown[0]!r}; allowed: "
                             f"{', '.join(DECLARATION_KEYS)}")
    values = dict(table)
    if values.get("equation") is not None:
        both = [k for k in EQUATION_PARTS if k in values]
        if both:
            raise ParameterError(f"field {name!r}: give either equation or {both[0]}, not "
                                 f"both (the equation says {', '.join(EQUATION_PARTS)})")
    if "parameters" in values:
        values["parameters"] = _checked_parameters(name, values["parameters"])
    if values.get("bounds") is not None:
        values["bounds"] = tuple(values["bounds"])
    return FieldDeclaration(name=name, **values)


def _checked_parameters(name: str, value) -> tuple[tuple[str, float], ...]:
    pairs = named_numbers(value, f"field {name!r}: parameters={value!r:.60}")
    for key, number in pairs:
        if not (isinstance(key, str) and key.isidentifier()) or key in RESERVED_NAMES:
            raise ParameterError(f"field {name!r}: parameter name {key!r} must be an identifier "
                                 "that is not a field, function or balance name")
        if not is_finite_number(number):
            raise ParameterError(f"field {name!r}: parameter {name}.{key}={number!r} must be a "
                                 "finite number")
    return tuple(sorted((k, float(v)) for k, v in pairs))


def _with_equation(d: FieldDeclaration) -> FieldDeclaration:
    """``d`` with the parts its equation says (refused if they contradict it)."""
    parts = parse_equation(d.equation, d.name)
    said = {"source": parts.source, "diffusivity": parts.diffusivity,
            "transport": parts.transport}
    for key, value in said.items():
        mine = getattr(d, key)
        if mine != DECLARATION_KEYS[key] and mine != value:
            raise ParameterError(f"field {d.name!r}: {key}={mine!r} contradicts its equation "
                                 f"(which gives {value!r}); give one of them")
    return replace(d, **said)


def _checked(d: FieldDeclaration, taken) -> FieldDeclaration:
    if d.equation is not None:
        d = _with_equation(d)
    texts = {"source": d.source, "initial": d.initial, "inlet": d.inlet, "walls": d.walls}
    if d.diffusivity is not None:
        texts["diffusivity"] = d.diffusivity
    for key, text in texts.items():
        if not isinstance(text, str) or not text.strip():
            raise ParameterError(f"field {d.name!r}: {key}={text!r} must be an expression text")
    for key in ("long_name", "units"):
        value = getattr(d, key)
        if value is not None and not isinstance(value, str):
            raise ParameterError(f"field {d.name!r}: {key}={value!r} must be a string")
    if not isinstance(d.transport, bool):
        raise ParameterError(f"field {d.name!r}: transport={d.transport!r} must be true or false")
    if d.scheme not in SCHEMES:
        raise ParameterError(f"field {d.name!r}: scheme={d.scheme!r}; allowed: "
                             f"{', '.join(SCHEMES)}")
    if d.bounds is not None:
        ok = (len(d.bounds) == 2 and all(isinstance(b, numbers.Real) and not isinstance(b, bool)
                                         for b in d.bounds) and d.bounds[0] <= d.bounds[1])
        if not ok:
            raise ParameterError(f"field {d.name!r}: bounds={list(d.bounds)!r} must be "
                                 "[low, high] with low <= high")
    clash = sorted(set(d.own) & set(taken))
    if clash:
        raise ParameterError(f"field {d.name!r}: its parameter {clash[0]!r} has the name of a "
                             "scene parameter; choose another")
    return replace(d, bounds=None if d.bounds is None else tuple(float(b) for b in d.bounds))
