"""A declared parameter: name, type, default, allowed range, unit, meaning, user.

One :class:`Parameter` declares everything about a value a user may set, and
is the only place that checks it.  Each module declares the parameters it
uses (a balance in its ``parameters`` class attribute, the geometry and the
solvers in module tuples such as ``GRID_PARAMETERS``) and checks values with
them; the scene's table (``fipymodel.scenes.parameters.PARAMETERS``) collects
those declarations.  A balance written outside the package declares its own::

    from fipymodel.parameter import Parameter, number

    D = Parameter("D", float, default=0.1, low=0.0, low_open=True, unit="1",
                  doc="diffusivity", used_by="scalar")
    D.check(0.5)        # 0.5; D.check(0) raises ParameterError naming D
    D.parse("0.5")      # a ``--set D=0.5`` string, converted and checked
    D = number("D", float, 0.1, 0.0, 1e3, "diffusivity", low_open=True,
               used_by="scalar")          # the same with a finite upper bound

:func:`number`, :func:`switch` and :func:`choice` are the short forms of the
three kinds; :func:`used_by` names the user of a group of them.

A foundation module: it imports nothing from fipymodel.
"""

from __future__ import annotations

import collections.abc
import dataclasses
import json
import math
import numbers
import textwrap
from dataclasses import KW_ONLY, dataclass
from typing import Any, Iterable

import numpy as np

__all__ = ["Parameter", "ParameterError", "FLOATS", "TEXTS", "VERTICES", "choice", "is_finite_number",
           "named_numbers", "number", "parameter_docs", "parameter_table", "switch", "used_by"]

#: ``kind`` of a parameter holding a tuple of numbers (each within low, high)
FLOATS = tuple[float, ...]
#: ``kind`` of a parameter holding points ``((x, y), ...)`` (a polygon's vertices)
VERTICES = tuple[tuple[float, float], ...]
#: ``kind`` of a parameter holding expression texts (a prescribed velocity ``[vx, vy]``)
TEXTS = tuple[str, ...]


class ParameterError(ValueError):
    """A parameter name, type or value that is not allowed."""


def _is_bool(value) -> bool:
    return isinstance(value, (bool, np.bool_))


@dataclass(frozen=True)
class Parameter:
    """One parameter and its rules.

    Parameters
    ----------
    name : str
        The name (a keyword of ``Scene``, a ``--set`` name, a result attribute).
    kind : type or tuple
        ``float``, ``int``, ``bool``, a tuple of allowed strings,
        :data:`FLOATS` (a tuple of numbers, each within ``low``, ``high``) or
        :data:`VERTICES` (a tuple of ``(x, y)`` pairs of finite numbers) or
        :data:`TEXTS` (a tuple of non-empty texts, e.g. expressions).
    default
        The value when none is given (checked like any other value).
    optional : bool
        None is allowed: "not given" (the default of an alternative input,
        e.g. ``wall_angle`` instead of ``H1``).
    low, high : float, optional
        Allowed range of a number (None: unbounded); ``low_open`` makes it
        ``value > low`` instead of ``value >= low``.
    unit : str
        Unit of a number ("1": dimensionless); empty for a switch or a choice.
    used_by : str
        The part of the model that reads it ("flow", "microinertia", ...).
    doc : str
        Its meaning, one line.
    callable_ok : bool
        A choice that also accepts a Python callable (a user law).
    expression_ok : bool
        A choice that also accepts any other non-empty string as an
        expression (a law text); the law factory parses it, a built-in name
        taking precedence over an expression of the same spelling.
    """

    name: str
    kind: Any
    default: Any
    _: KW_ONLY
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    unit: str = ""
    used_by: str = ""
    doc: str = ""
    callable_ok: bool = False
    optional: bool = False
    expression_ok: bool = False

    def __post_init__(self):
        if not self.name.isidentifier():
            raise ParameterError(f"parameter name {self.name!r} must be a Python identifier")
        numeric = self.kind in (float, int) or self.is_floats or self.is_vertices
        if not (numeric or self.kind is bool or self.is_choice or self.is_texts):
            raise ParameterError(f"parameter {self.name}: kind={self.kind!r} must be float, int, "
                                 "bool, FLOATS, VERTICES, TEXTS or a tuple of allowed strings")
        if numeric != bool(self.unit):
            raise ParameterError(f"parameter {self.name}: unit={self.unit!r}; a number declares "
                                 "its unit ('1' if dimensionless), a switch or a choice none")
        if self.low is not None and self.high is not None and self.low > self.high:
            raise ParameterError(f"parameter {self.name}: low={self.low} is above "
                                 f"high={self.high}")
        try:
            default = self.check(self.default)
        except ParameterError as exc:
            raise ParameterError(f"the default of {self.name} is not allowed: {exc}") from None
        object.__setattr__(self, "default", default)

    @property
    def is_floats(self) -> bool:
        """True for a parameter that takes a tuple of numbers (:data:`FLOATS`)."""
        return self.kind == FLOATS

    @property
    def is_vertices(self) -> bool:
        """True for a parameter that takes ``(x, y)`` pairs (:data:`VERTICES`)."""
        return self.kind == VERTICES

    @property
    def is_texts(self) -> bool:
        """True for a parameter that takes a tuple of texts (:data:`TEXTS`)."""
        return self.kind == TEXTS

    @property
    def is_choice(self) -> bool:
        """True for a parameter that takes one of a tuple of strings."""
        kind = self.kind
        return isinstance(kind, tuple) and bool(kind) and all(isinstance(k, str) for k in kind)

    @property
    def annotation(self):
        """The Python type of the value (the Scene field's annotation)."""
        if self.is_floats or self.is_vertices or self.is_texts:
            kind = self.kind
        elif self.is_choice:
            kind = str | collections.abc.Callable if self.callable_ok else str
        else:
            kind = self.kind
        return kind | None if self.optional else kind

    @property
    def type_name(self) -> str:
        """The type in words, numpydoc style (``float``, ``{'a', 'b'}``, ...)."""
        if self.is_floats:
            text = "tuple of float"
        elif self.is_vertices:
            text = "tuple of (x, y)"
        elif self.is_texts:
            text = "tuple of str"
        elif self.is_choice:
            text = "{" + ", ".join(repr(k) for k in self.kind) + "}"
            text += (" or expression" * self.expression_ok) + (" or callable" * self.callable_ok)
        else:
            text = self.kind.__name__
        return text + " or None" if self.optional else text

    def describe_range(self) -> str:
        """What is allowed, in words (the text of every error message)."""
        if self.is_choice:
            text = ("one of " + ", ".join(self.kind) + (" or an expression" * self.expression_ok)
                    + (" or a callable" * self.callable_ok))
        elif self.kind is bool:
            text = "true or false"
        elif self.is_vertices:
            text = "a list of [x, y] pairs of finite numbers"
        elif self.is_texts:
            text = "a list of expression texts"
        else:
            return "each in " + self._interval() if self.is_floats else self._range()
        return text + self._none_text()

    def _none_text(self) -> str:
        return " or none (not given)" if self.optional else ""

    def _interval(self) -> str:
        lo = "-inf" if self.low is None else repr(self.low)
        hi = "inf" if self.high is None else repr(self.high)
        return f"{'(' if self.low_open else '['}{lo}, {hi}]"

    def _range(self, element: bool = False) -> str:
        """The interval of one number, with "or none" for an optional parameter."""
        return self._interval() + ("" if element else self._none_text())

    def check(self, value):
        """``value`` converted to this parameter's type; ParameterError if not allowed."""
        if value is None and self.optional:
            return None
        if self.is_vertices:
            return self._check_vertices(value)
        if self.is_texts:
            if (isinstance(value, (str, bytes)) or not isinstance(value, collections.abc.Sequence)
                    or not all(isinstance(v, str) and v.strip() for v in value) or not value):
                raise ParameterError(f"parameter {self.name}={value!r} must be "
                                     f"{self.describe_range()}, e.g. [\"0\", \"-1\"]")
            return tuple(v.strip() for v in value)
        if self.is_choice:
            if callable(value) and self.callable_ok:
                return value
            if self.expression_ok and isinstance(value, str) and value.strip():
                return value if value in self.kind else value.strip()
            if not isinstance(value, str) or value not in self.kind:
                raise ParameterError(f"parameter {self.name}={value!r} is not allowed; "
                                     f"allowed: {self.describe_range()}")
            return value
        if self.kind is bool:
            if _is_bool(value):
                return bool(value)
            raise ParameterError(f"parameter {self.name}={value!r} must be true or false")
        if self.is_floats:
            if isinstance(value, (str, bytes)) or not isinstance(value, (collections.abc.Sequence,
                                                                        np.ndarray)):
                raise ParameterError(f"parameter {self.name}={value!r} must be a list of numbers, "
                                     f"{self.describe_range()}")
            return tuple(self._check_number(v, float, element=True) for v in value)
        return self._check_number(value, self.kind)

    def _check_vertices(self, value) -> tuple[tuple[float, float], ...]:
        """``((x, y), ...)`` from a sequence of pairs of finite numbers."""
        def is_sequence(v):
            return (isinstance(v, (collections.abc.Sequence, np.ndarray))
                    and not isinstance(v, (str, bytes)))

        if not is_sequence(value):
            raise ParameterError(f"parameter {self.name}={value!r} must be "
                                 f"{self.describe_range()}")
        points = []
        for k, pair in enumerate(value):
            if not (is_sequence(pair) and len(pair) == 2) or not all(
                    isinstance(v, numbers.Real) and not _is_bool(v) and math.isfinite(v)
                    for v in pair):
                raise ParameterError(f"parameter {self.name} vertex {k} = {pair!r} must be a "
                                     "pair [x, y] of finite numbers")
            points.append((float(pair[0]), float(pair[1])))
        return tuple(points)

    def _check_number(self, value, kind, element=False):
        """One number of kind ``kind`` in range (``element``: one of a tuple's numbers)."""
        def shown(v):
            return f"{self.name} element {v!r}" if element else f"{self.name}={v!r}"

        allowed = self._range(element)
        if _is_bool(value) or not isinstance(value, numbers.Real):
            raise ParameterError(f"parameter {shown(value)} must be a number "
                                 f"in {allowed}")
        value = int(value) if isinstance(value, numbers.Integral) else float(value)
        if isinstance(value, float) and not math.isfinite(value):
            raise ParameterError(f"parameter {shown(value)} must be finite; "
                                 f"allowed range {allowed}")
        if kind is int:
            if int(value) != value:
                raise ParameterError(f"parameter {shown(value)} must be an integer "
                                     f"in {allowed}")
            value = int(value)
        elif isinstance(value, int):
            value = float(value) if abs(value) < 1e300 else (math.inf if value > 0 else -math.inf)
        low, high = self.low, self.high
        too_low = low is not None and (value <= low if self.low_open else value < low)
        too_high = high is not None and value > high
        if too_low or too_high:
            raise ParameterError(f"parameter {shown(value)} is out of range; "
                                 f"allowed: {allowed}")
        return value

    def parse(self, text: str):
        """A command-line string (``--set NAME=TEXT``) converted and checked."""
        text = text.strip()
        if self.optional and text.lower() == "none":
            return None
        if self.is_texts:
            try:
                return self.check(json.loads(text))
            except json.JSONDecodeError as exc:
                raise ParameterError(f"parameter {self.name}={text!r} must be "
                                     f"{self.describe_range()}, written [\"vx\", \"vy\"] "
                                     f"({exc.msg} at character {exc.pos})") from None
        if self.is_vertices:
            try:
                points = json.loads(text)
            except json.JSONDecodeError as exc:
                raise ParameterError(f"parameter {self.name}={text!r} must be "
                                     f"{self.describe_range()}, written [[x, y], ...] "
                                     f"({exc.msg} at character {exc.pos})") from None
            return self.check(points)
        if self.kind is bool:
            word = text.lower()
            if word in ("true", "1", "yes", "on"):
                return True
            if word in ("false", "0", "no", "off"):
                return False
            raise ParameterError(f"parameter {self.name}={text!r} must be true or false")
        if self.is_choice:
            return self.check(text)
        if self.is_floats:
            words = [w.strip() for w in text.split(",") if w.strip()]
            try:
                return self.check(tuple(float(w) for w in words))
            except ValueError as exc:
                if isinstance(exc, ParameterError):
                    raise
                raise ParameterError(f"parameter {self.name}={text!r} must be comma-separated "
                                     f"numbers, {self.describe_range()}") from None
        try:
            value = float(text)
        except ValueError:
            raise ParameterError(f"parameter {self.name}={text!r} must be a number in "
                                 f"{self.describe_range()}") from None
        return self.check(value)

    def doc_entry(self) -> str:
        """This parameter as a numpydoc ``Parameters`` entry."""
        facts = [f"Allowed: {self.describe_range()}"]
        if self.unit:
            facts.append(f"unit {self.unit}")
        if self.used_by:
            facts.append(f"used by {self.used_by}")
        text = (self.doc[:1].upper() + self.doc[1:] + ".  " if self.doc else "") + "; ".join(facts)
        return (f"{self.name} : {self.type_name}, default {self.default!r}\n"
                + textwrap.fill(text + ".", width=75, initial_indent="    ",
                                subsequent_indent="    ", break_on_hyphens=False,
                                break_long_words=False))


def named_numbers(value, what: str) -> list[tuple]:
    """``value`` (a mapping, or (name, number) pairs) as a list of pairs; ParameterError
    saying that ``what`` must be a mapping name -> number otherwise."""
    pairs = value.items() if isinstance(value, dict) else value
    try:
        return [(name, number) for name, number in pairs]
    except (TypeError, ValueError):
        raise ParameterError(f"{what} must be a mapping name -> number, e.g. "
                             "{'n_exp': 2.0}") from None


def is_finite_number(value) -> bool:
    """A real, finite number that is not a bool."""
    return (not isinstance(value, bool) and isinstance(value, numbers.Real)
            and math.isfinite(value))


def number(name: str, kind: Any, default, low: float, high: float, doc: str,
           **options) -> Parameter:
    """A number in ``[low, high]``: ``kind`` is ``float``, ``int`` or :data:`FLOATS`.

    ``options`` are the other :class:`Parameter` fields (``low_open``,
    ``used_by``, ...); ``unit`` is "1" (dimensionless) unless given.
    """
    options.setdefault("unit", "1")
    return Parameter(name, kind, default, low=low, high=high, doc=doc, **options)


def switch(name: str, default: bool, doc: str, **options) -> Parameter:
    """A true/false parameter (``options``: other :class:`Parameter` fields)."""
    return Parameter(name, bool, default, doc=doc, **options)


def choice(name: str, allowed: tuple[str, ...], default: str, doc: str, **options) -> Parameter:
    """One of the strings ``allowed`` (``options``: other :class:`Parameter`
    fields, e.g. ``callable_ok=True`` for a law that may be a Python callable,
    ``expression_ok=True`` for one that may be an expression text)."""
    return Parameter(name, tuple(allowed), default, doc=doc, **options)


def used_by(user: str, *parameters: Parameter) -> tuple[Parameter, ...]:
    """``parameters`` with ``used_by`` set to ``user`` (a group's declaration);
    one that already names ``user`` is kept as it is (the same object)."""
    return tuple(p if p.used_by == user else dataclasses.replace(p, used_by=user)
                 for p in parameters)


def parameter_docs(parameters: Iterable[Parameter]) -> str:
    """The numpydoc entries of ``parameters``, one after the other."""
    return "\n".join(p.doc_entry() for p in parameters)


def parameter_table(parameters: Iterable[Parameter]) -> str:
    """A text table: name, default, allowed range, unit, used by, meaning."""
    header = ("name", "default", "allowed", "unit", "used by", "meaning")
    rows = [header] + [(p.name, str(p.default), p.describe_range(), p.unit or "-",
                        p.used_by or "-", p.doc) for p in parameters]
    caps = (24, 18, 32, 6, 14)          # a longer cell pushes its row on, the others stay aligned
    widths = [min(cap, max(len(row[i]) for row in rows)) for i, cap in enumerate(caps)]
    lines = []
    for row in rows:
        line = ""
        for cell, width in zip(row[:-1], widths):
            line += f"{cell:<{width}}  "
        lines.append((line + row[-1]).rstrip())
    return "\n".join(lines)
