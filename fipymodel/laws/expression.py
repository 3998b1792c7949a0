"""Laws as expressions: a text in named symbols, parsed without eval, compiled once.

The law language is split by concept: :mod:`fipymodel.laws.law_vocabulary`
(what a law may name, its budget, :class:`LawExpressionError`),
:mod:`fipymodel.laws.parsing` (the text to a sympy expression,
:func:`parse_law`) and :mod:`fipymodel.laws.guard` (no number leaves the
floats).  This module compiles a law to numpy; it re-exports the names its
callers use (:data:`FIELDS`, :data:`FUNCTIONS`, :class:`LawExpressionError`,
:func:`parse_law` and the ``MAX_*`` limits).

:class:`LawExpression` differentiates the expression with respect to each
field it contains (``Max``/``Min`` give ``Heaviside``, taken as 0 at 0 so
that d Max(p, 0)/dp = (p > 0); ``Abs`` gives ``sign``), and compiles value and
derivatives with ``sympy.lambdify`` to numpy, once per (text, fields,
parameter names); the parameter values are bound to the compiled functions
(as numpy floats), so a call takes the fields only and no sympy runs at solve time.  (Values
are bound, not substituted, because lambdify prints a sympy Float with 15
digits; number literals become exact rationals, and an exact number of more
than 4000 digits is printed as its float, the value Python would compute from
it.  Whether a field drops out, e.g. J at lam = 0, is decided on the exact
values.)  The compiled functions take their arguments under names of their
own (``_law_argument_0``, ...), so a field or parameter never meets the names
of the code lambdify prints: a parameter called ``sign``, ``exp``, ``numpy`` or
``law_max`` is only a symbol. Evaluation keeps numpy's floating-point warnings
to itself (a non-finite value is the caller's named error: the flow's
ViscosityError, the production law's LawError); a complex value raises
LawExpressionError.

A text given with its :class:`~fipymodel.laws.numpy_form.NumpyForm` (a
built-in law's) is neither parsed nor compiled where the form fits its fields
and parameter values (:meth:`~fipymodel.laws.numpy_form.NumpyForm.fits`): the
form's functions take the place of the compiled ones, and sympy is not
imported; ``expression`` parses the text when it is asked for.
"""

from __future__ import annotations

import functools
import math
from typing import Mapping

import numpy as np

from fipymodel.laws.guard import LOG10_2, Guard, Refused, bad_atoms, bad_part, lattice
from fipymodel.laws.law_vocabulary import (BUDGET, FIELDS, FUNCTIONS, MAX_ARGUMENTS, MAX_DEPTH,
                                           MAX_DERIVATIVE_NODES, MAX_LENGTH, MAX_NODES,
                                           MAX_POWER_DIGITS, LawExpressionError, quote, shown,
                                           sympy)
from fipymodel.laws.numpy_form import NumpyForm
from fipymodel.laws.parsing import parse_law

__all__ = ["FIELDS", "FUNCTIONS", "LawExpression", "LawExpressionError", "MAX_ARGUMENTS",
           "MAX_DEPTH", "MAX_DERIVATIVE_NODES", "MAX_LENGTH", "MAX_NODES", "MAX_POWER_DIGITS",
           "parse_law"]

#: exact numbers longer than this (digits) are compiled as their float
_PRINTED_DIGITS = 4_000

#: numpy versions of what lambdify would print badly (any number of Max/Min
#: arguments; Heaviside 0 at 0, like the built-in compression-only law)
_NUMPY = {"law_max": lambda *a: functools.reduce(np.maximum, a),
          "law_min": lambda *a: functools.reduce(np.minimum, a),
          "law_step": lambda x: np.heaviside(x, 0.0)}


@functools.cache
def _numpy_functions():
    """The sympy functions that lambdify prints as the :data:`_NUMPY` ones: max, min, step."""
    return (*lattice(), sympy.Function("law_step"))


def _numeric(expr):
    """``expr`` with the functions lambdify prints badly replaced by :data:`_NUMPY` ones,
    and exact numbers too long to print replaced by their float (the value Python
    would compute from them)."""
    law_max, law_min, law_step = _numpy_functions()
    long = {a: sympy.Rational(int(a.p) / int(a.q)) for a in expr.atoms(sympy.Rational)
            if max(int(a.p).bit_length(), int(a.q).bit_length()) * LOG10_2 > _PRINTED_DIGITS}
    if long:
        expr = expr.xreplace(long)
    expr = expr.replace(sympy.DiracDelta, lambda *a: sympy.Integer(0))  # derivative a.e.
    expr = expr.replace(sympy.Heaviside, lambda *a: law_step(a[0]))
    return expr.replace(sympy.Max, law_max).replace(sympy.Min, law_min)


def _parts(expr, limit: int) -> int:
    """The number of nodes of ``expr``, counted up to ``limit`` + 1 (iteratively)."""
    count, stack = 0, [expr]
    while stack and count <= limit:
        node = stack.pop()
        count += 1
        stack.extend(node.args)
    return count


@functools.lru_cache(maxsize=256)
def _compiled(text: str, fields: tuple[str, ...], parameters: tuple[str, ...], what: str,
              names: tuple[str, ...]):
    """(expression, symbolic fields, used parameters, value function, {field: derivative},
    {field: derivative expression})."""
    expr = parse_law(text, fields=fields, parameters=parameters, what=what, names=names)
    try:
        return _compile(expr, text, fields, what)
    except RecursionError:
        raise LawExpressionError(f"{what} {quote(text)} is nested too deeply for sympy; "
                                 f"{BUDGET}") from None


def _compile(expr, text, fields, what):
    free = {s.name for s in expr.free_symbols}
    used_fields = tuple(f for f in fields if f in free)
    used_params = tuple(sorted(free - set(used_fields)))
    # the compiled functions' arguments get names of their own: lambdify puts each
    # argument's name into the namespace of the code it prints, where a parameter
    # called sign or law_max would shadow numpy's sign or the helper law_max
    renamed = {sympy.Symbol(n, real=True): sympy.Symbol(f"_law_argument_{i}", real=True)
               for i, n in enumerate(used_fields + used_params)}
    args = list(renamed.values())
    modules = [_NUMPY, "numpy"]

    def compile_(e):
        return sympy.lambdify(args, _numeric(e.xreplace(renamed)), modules=modules, cse=True)

    guard = Guard()
    derivatives, expressions = {}, {}
    for f in used_fields:
        d = sympy.diff(expr, sympy.Symbol(f, real=True))
        if d.has(sympy.Derivative, sympy.Subs):
            raise LawExpressionError(f"{what} {quote(text)}: sympy cannot differentiate it "
                                     f"with respect to {f} ({shown(d)})")
        if _parts(d, MAX_DERIVATIVE_NODES) > MAX_DERIVATIVE_NODES:
            raise LawExpressionError(f"{what} {quote(text)}: its derivative with respect to "
                                     f"{f} has more than {MAX_DERIVATIVE_NODES} parts; "
                                     "write a simpler law")
        try:
            guard.info(d)
        except Refused as exc:
            raise LawExpressionError(f"{what} {quote(text)}: a part of its derivative with "
                                     f"respect to {f} {exc.problem}") from None
        bad = bad_part(d, depth=None)
        if bad is not None:
            raise LawExpressionError(f"{what} {quote(text)}: its derivative with respect to "
                                     f"{f} {bad_atoms()[bad]} (it is {shown(d)}); a law must "
                                     "be real and finite")
        derivatives[f] = compile_(d)
        expressions[f] = d
    return expr, used_fields, used_params, compile_(expr), derivatives, expressions


@functools.lru_cache(maxsize=256)
def _bound(text: str, fields: tuple[str, ...], parameters: tuple[str, ...], what: str,
           names: tuple[str, ...], values: tuple[float, ...]):
    """(exact expression at the parameter values, the fields it contains), with the law
    and the derivatives of those fields checked there (finite, real, within floats)."""
    expr, symbolic_fields, used, _, _, derivatives = _compiled(text, fields, parameters, what,
                                                               names)
    at = ", ".join(f"{n}={v!r}" for n, v in zip(used, values))
    for name, value in zip(used, values):
        if not math.isfinite(value):
            raise LawExpressionError(f"{what} {quote(text)}: parameter {name}={value!r} is "
                                     "not finite")
    replace = {sympy.Symbol(n, real=True): sympy.Rational(v) for n, v in zip(used, values)}
    guard = Guard()

    def bind(e, part):
        try:
            exact = guard.rebuild(e, replace)
        except Refused as exc:
            raise LawExpressionError(f"{what} {quote(text)} at the parameter values {at}: "
                                     f"{exc.part or part} {exc.problem}") from None
        bad = bad_part(exact, depth=None)
        if bad is None:
            return exact
        if bad is sympy.I:
            raise LawExpressionError(f"{what} {quote(text)}: {part} is complex, not real, at the "
                                     f"parameter values {at} (it becomes {shown(exact)})")
        raise LawExpressionError(f"{what} {quote(text)}: {part} is undefined at the parameter "
                                 f"values {at} (it becomes {shown(exact)})")

    exact = bind(expr, "the law")
    names_left = {s.name for s in exact.free_symbols}
    arguments = tuple(f for f in symbolic_fields if f in names_left)
    for f in arguments:
        bind(derivatives[f], f"its derivative with respect to {f}")
    return exact, arguments


def _shaped(value, shape) -> np.ndarray:
    out = np.asarray(value, dtype=float)
    return out if out.shape == shape else np.array(np.broadcast_to(out, shape))


class LawExpression:
    """A law text compiled to numpy, with its parameter values bound.

    ``arguments`` are the fields the law depends on at these parameter values
    (exactly: ``lam = 0`` removes J from ``exp(-lam*(J - 1))``); a law with
    none is ``constant``.  ``names`` (the built-in laws) are listed when a
    symbol is unknown (a misspelt name).  :meth:`value` and :meth:`derivative`
    take the fields by name (or positionally, in the order of ``fields``) and
    return arrays of their broadcast shape.  ``form``: the text's numpy form
    (a built-in law's), used instead of parsing where it fits.
    """

    def __init__(self, text: str, *, fields: tuple[str, ...], parameters: Mapping[str, float],
                 what: str = "law", names: tuple[str, ...] = (), form: NumpyForm | None = None):
        self.text = text.strip() if isinstance(text, str) else text
        self.fields = tuple(fields)
        self.what = what
        self._key = key = (self.text, self.fields, tuple(sorted(parameters)), what, tuple(names))
        #: the numpy form standing for the parsed text (None: the text was parsed)
        self.form = form if form is not None and form.fits(self.fields, parameters) else None
        if self.form is None:
            _, self._symbolic_fields, used, self._value, self._derivatives, _ = _compiled(*key)
        else:                                # no sympy: fits() vouches for the parsed checks
            used, self._symbolic_fields = self.form.parameters, self.form.fields
            self._value, self._derivatives = self.form.value, dict(self.form.derivatives)
        values = tuple(float(parameters[name]) for name in used)
        # numpy scalars: numpy's arithmetic (no Python OverflowError) for the parameters
        self._parameters = tuple(np.float64(v) for v in values)
        if self.form is None:
            exact, self.arguments = _bound(*key, values)
        else:                                # a constant form is its one parameter
            self.arguments = self.form.fields
            exact = None if self.arguments else values[0]
        self.constant = not self.arguments
        self.constant_value = self._constant(exact) if self.constant else None

    @property
    def expression(self):
        """The sympy expression of the text (parsed now if a numpy form stood for it)."""
        return _compiled(*self._key)[0]

    def _constant(self, exact) -> float:
        try:
            value = float(exact)
        except (TypeError, ValueError, OverflowError):
            raise LawExpressionError(f"{self.what} {quote(self.text)} is the constant "
                                     f"{shown(exact)}, not a real number") from None
        if not np.isfinite(value):
            raise LawExpressionError(f"{self.what} {quote(self.text)} is the constant {value}")
        return value

    def _inputs(self, args, values) -> tuple[tuple, list]:
        """(shape, positional inputs of the compiled functions) from the given fields."""
        if len(args) > len(self.fields):
            raise TypeError(f"{self.what} {self.text!r} takes the fields {self.fields}")
        given = dict(zip(self.fields, args))
        unknown = [k for k in values if k not in self.fields or k in given]
        if unknown:
            raise TypeError(f"{self.what} {self.text!r} takes the fields {self.fields}, "
                            f"not {unknown[0]!r} (or twice)")
        given.update(values)
        missing = [f for f in self.arguments if f not in given]
        if missing:
            raise TypeError(f"{self.what} {self.text!r} needs the field {missing[0]!r}")
        arrays = {k: np.asarray(v, dtype=float) for k, v in given.items()}
        shape = np.broadcast_shapes(*(a.shape for a in arrays.values())) if arrays else ()
        # a field the parameter values removed (lam = 0) and the caller left out
        # enters as 0 (the balances hand over every field they supply)
        inputs = [arrays.get(f, 0.0) for f in self._symbolic_fields]
        return shape, inputs + list(self._parameters)

    def _evaluated(self, function, inputs, shape, quantity: str) -> np.ndarray:
        """``function(*inputs)`` without numpy's warnings, as a real array of ``shape``."""
        with np.errstate(all="ignore"):
            try:
                out = function(*inputs)
            except (OverflowError, ZeroDivisionError) as exc:
                raise LawExpressionError(f"{self.what} {quote(self.text)} cannot be evaluated"
                                         f"{quantity} ({exc})") from None
        if np.iscomplexobj(out):
            raise LawExpressionError(f"{self.what} {quote(self.text)} gave complex values"
                                     f"{quantity}; a law must be real")
        return _shaped(out, shape)

    def value(self, *args, **fields) -> np.ndarray:
        """The law's value at the given fields."""
        shape, inputs = self._inputs(args, fields)
        if self.constant:
            return np.full(shape, self.constant_value)
        return self._evaluated(self._value, inputs, shape, "")

    def derivative(self, name: str, *args, **fields) -> np.ndarray:
        """d law / d ``name`` at the given fields (0 for a field it does not contain)."""
        if name not in self.fields:
            raise ValueError(f"{self.what} {self.text!r} has no field {name!r}; "
                             f"its fields: {', '.join(self.fields)}")
        shape, inputs = self._inputs(args, fields)
        if name not in self.arguments:
            return np.zeros(shape)
        return self._evaluated(self._derivatives[name], inputs, shape,
                               f" for its derivative with respect to {name}")

    def __repr__(self):
        return f"LawExpression({self.text!r}, fields={self.fields})"
