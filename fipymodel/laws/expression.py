"""Laws as expressions: a text in named symbols, parsed without eval, compiled once.

A law text such as ``"eta0 + (eta_star - eta0)*exp(-lam*(J - 1))"`` is read
with :func:`ast.parse` and built into a sympy expression node by node (never
Python's ``eval``).  Allowed: numbers, names, ``+ - * / **``, unary ``-`` and
``+``, and calls of :data:`FUNCTIONS`; anything else (attribute access,
subscripts, keywords, lambdas, comprehensions, comparisons, ...) is refused
with :class:`LawExpressionError`, naming what and where (column).

Names are bound in this order: the fields the law may depend on, then the
parameters (both as plain real sympy Symbols, so ``gamma``, ``beta``, ``S``,
``N``, ``E``, ``I`` stay symbols), then the constant ``pi``.  Any other name
is an error that lists the allowed symbols and functions; a field the caller
cannot supply (``p`` in a viscosity law) is an error naming the field.

:class:`LawExpression` differentiates the expression with respect to each
field it contains (``Max``/``Min`` give ``Heaviside``, taken as 0 at 0 so
that d Max(p, 0)/dp = (p > 0); ``Abs`` gives ``sign``), and compiles value and
derivatives with ``sympy.lambdify`` to numpy, once per (text, fields,
parameter names); the parameter values are bound to the compiled functions,
so a call takes the fields only and no sympy runs at solve time.  (Values
are bound, not substituted, because lambdify prints a sympy Float with 15
digits; number literals become exact rationals.  Whether a field drops out,
e.g. J at lam = 0, is decided on the exact values.)
"""

from __future__ import annotations

import ast
import functools
from typing import Mapping

import numpy as np

from fipymodel.parameter import ParameterError

__all__ = ["FIELDS", "FUNCTIONS", "LawExpression", "LawExpressionError", "parse_law"]



class _LazySympy:
    """sympy, imported on first use: only laws declared as text need it, so
    ``import fipymodel`` does not pay for it (about 0.4 s)."""

    def __getattr__(self, name):
        import sympy as module
        return getattr(module, name)


sympy = _LazySympy()


def _sympy_function(name: str):
    return lambda *args: getattr(sympy, name)(*args)


#: the functions a law may call, by the name it is written with
FUNCTIONS = {**{name: _sympy_function(target) for name, target in (
    ("exp", "exp"), ("log", "log"), ("sqrt", "sqrt"), ("sin", "sin"), ("cos", "cos"),
    ("tan", "tan"), ("sinh", "sinh"), ("cosh", "cosh"), ("tanh", "tanh"), ("Abs", "Abs"),
    ("abs", "Abs"), ("Max", "Max"), ("max", "Max"), ("Min", "Min"), ("min", "Min"))},
             "Heaviside": lambda x: sympy.Heaviside(x, 0)}
#: functions of any number (>= 1) of arguments; the others take exactly one
VARIADIC = ("Max", "max", "Min", "min")
#: constants a law may use when no symbol of that name is declared (sympy's)
CONSTANTS = ("pi",)
#: every field of the model a law might name, and what it is
FIELDS = {"vx": "horizontal velocity", "vy": "vertical velocity", "p": "pressure",
          "J": "microinertia", "T": "temperature (energy balance)",
          "omega": "spin (spin balance)"}
#: coordinates: no law depends on them
COORDINATES = ("x", "y", "t")

#: numpy versions of what lambdify would print badly (any number of Max/Min
#: arguments; Heaviside 0 at 0, like the built-in compression-only law)
_NUMPY = {"law_max": lambda *a: functools.reduce(np.maximum, a),
          "law_min": lambda *a: functools.reduce(np.minimum, a),
          "law_step": lambda x: np.heaviside(x, 0.0)}


@functools.cache
def _numpy_functions():
    """The sympy functions that lambdify prints as the :data:`_NUMPY` ones: max, min, step."""
    return tuple(sympy.Function(name) for name in _NUMPY)


_OPERATORS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}
_OTHER_OPERATORS = {ast.FloorDiv: "//", ast.Mod: "%", ast.MatMult: "@",
                    ast.BitXor: "^ (a power is **)", ast.BitAnd: "&", ast.BitOr: "|",
                    ast.LShift: "<<", ast.RShift: ">>"}
_REFUSED = {ast.Attribute: "attribute access", ast.Subscript: "a subscript",
            ast.Lambda: "a lambda", ast.ListComp: "a comprehension",
            ast.SetComp: "a comprehension", ast.DictComp: "a comprehension",
            ast.GeneratorExp: "a comprehension", ast.Compare: "a comparison",
            ast.BoolOp: "a boolean operator", ast.IfExp: "a conditional expression",
            ast.NamedExpr: "an assignment", ast.Starred: "a starred argument",
            ast.JoinedStr: "a string", ast.List: "a list", ast.Tuple: "a tuple",
            ast.Dict: "a dict", ast.Set: "a set"}


class LawExpressionError(ParameterError):
    """A law text that cannot be parsed, names what is not allowed, or fails on its parameters."""


def _located(what: str, text: str, problem: str, line: int, column: int) -> LawExpressionError:
    """The error of ``problem`` at ``column`` (1-based) of ``text``, with the line and a caret."""
    shown = text.splitlines()[line - 1] if text.splitlines() else text
    where = f"column {column}" if "\n" not in text else f"line {line}, column {column}"
    return LawExpressionError(f"{what} {text!r}, {where}: {problem}\n    {shown}\n"
                              f"    {' ' * max(column - 1, 0)}^")


class _Builder:
    """The sympy expression of an AST, node by node (a whitelist)."""

    def __init__(self, text: str, what: str, symbols: dict, fields: tuple[str, ...],
                 names: tuple[str, ...]):
        self.text, self.what, self.symbols, self.fields = text, what, symbols, fields
        self.names = names

    def fail(self, node: ast.AST, problem: str) -> LawExpressionError:
        line = getattr(node, "lineno", 1)
        source = self.text.splitlines()[line - 1] if self.text.splitlines() else self.text
        # col_offset counts UTF-8 bytes: back to characters
        offset = node.value.end_col_offset if isinstance(node, ast.Attribute) else node.col_offset
        column = len(source.encode()[:offset].decode(errors="ignore")) + 1
        return _located(self.what, self.text, problem, line, column)

    def build(self, node: ast.AST):
        kind = type(node)
        if kind is ast.Constant:
            return self.number(node)
        if kind is ast.Name:
            return self.name(node)
        if kind is ast.BinOp:
            return self.binary(node)
        if kind is ast.UnaryOp:
            return self.unary(node)
        if kind is ast.Call:
            return self.call(node)
        words = _REFUSED.get(kind, f"a {kind.__name__} expression")
        segment = ast.get_source_segment(self.text, node) or ""
        raise self.fail(node, f"{words} {segment!r} is not allowed in a law (only numbers, "
                              "symbols, + - * / **, and calls of " + ", ".join(FUNCTIONS) + ")")

    def number(self, node: ast.Constant):
        value = node.value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(node, f"the constant {value!r} is not a number")
        if isinstance(value, float) and not np.isfinite(value):
            raise self.fail(node, f"the number {ast.get_source_segment(self.text, node)} "
                                  "is not finite")
        # exact: a float's binary value as a rational, printed exactly by lambdify
        return sympy.Integer(value) if isinstance(value, int) else sympy.Rational(value)

    def name(self, node: ast.Name):
        name = node.id
        if name in self.symbols:
            return self.symbols[name]
        if name in CONSTANTS:
            return getattr(sympy, name)
        if name in FUNCTIONS:
            raise self.fail(node, f"the function {name!r} needs its argument: {name}(...)")
        if name in FIELDS:
            raise self.fail(node, f"the field {name!r} ({FIELDS[name]}) is not available to "
                                  f"this law; available fields: {', '.join(self.fields) or 'none'}")
        if name in COORDINATES:
            raise self.fail(node, f"the coordinate {name!r} is not available to a law")
        params = [s for s in self.symbols if s not in self.fields]
        raise self.fail(node, f"unknown symbol {name!r}; allowed symbols: fields "
                              f"{', '.join(self.fields) or 'none'}; parameters "
                              f"{', '.join(params) or 'none'}; constant pi; functions "
                              f"{', '.join(FUNCTIONS)}"
                              + (f" (or a built-in law: {', '.join(self.names)})"
                                 if self.names else ""))

    def binary(self, node: ast.BinOp):
        op = type(node.op)
        if op not in _OPERATORS:
            raise self.fail(node, f"the operator {_OTHER_OPERATORS.get(op, op.__name__)} in "
                                  f"{ast.get_source_segment(self.text, node)!r} is not allowed "
                                  "(allowed: + - * / **)")
        a, b = self.build(node.left), self.build(node.right)
        if op is ast.Div and b == 0:
            raise self.fail(node, "division by zero")
        return {ast.Add: lambda: a + b, ast.Sub: lambda: a - b, ast.Mult: lambda: a * b,
                ast.Div: lambda: a / b, ast.Pow: lambda: a ** b}[op]()

    def unary(self, node: ast.UnaryOp):
        if isinstance(node.op, ast.USub):
            return -self.build(node.operand)
        if isinstance(node.op, ast.UAdd):
            return self.build(node.operand)
        raise self.fail(node, f"the unary operator {type(node.op).__name__} is not allowed "
                              "(allowed: - and +)")

    def call(self, node: ast.Call):
        func = node.func
        if not isinstance(func, ast.Name):
            if type(func) in _REFUSED:
                self.build(func)             # refused with its own words (attribute access, ...)
            raise self.fail(node, f"only a function name can be called, not "
                                  f"{ast.get_source_segment(self.text, func)!r}")
        name = func.id
        if name in self.symbols:
            raise self.fail(func, f"{name!r} is a symbol, not a function")
        if name not in FUNCTIONS:
            raise self.fail(func, f"unknown function {name!r}; allowed functions: "
                                  f"{', '.join(FUNCTIONS)}")
        if node.keywords:
            raise self.fail(node.keywords[0], f"keyword argument "
                                              f"{node.keywords[0].arg or '**'!r} of {name} "
                                              "is not allowed")
        args = [self.build(a) for a in node.args]
        if (name in VARIADIC and not args) or (name not in VARIADIC and len(args) != 1):
            wanted = "at least one argument" if name in VARIADIC else "exactly one argument"
            raise self.fail(node, f"{name} takes {wanted}, got {len(args)}")
        return FUNCTIONS[name](*args)


def parse_law(text: str, *, fields: tuple[str, ...], parameters, what: str = "law",
              names: tuple[str, ...] = ()):
    """The sympy expression of ``text`` in real Symbols named ``fields`` and
    ``parameters`` (names); LawExpressionError naming the problem (and, for
    an unknown symbol, the built-in law ``names``)."""
    if not isinstance(text, str) or not text.strip():
        raise LawExpressionError(f"{what} {text!r} must be a non-empty expression text")
    text = text.strip()
    clash = sorted(set(fields) & set(parameters))
    if clash:
        raise LawExpressionError(f"{what} {text!r}: parameter {clash[0]!r} has the name of a "
                                 f"field of the law ({', '.join(fields)})")
    symbols = {name: sympy.Symbol(name, real=True) for name in (*fields, *parameters)}
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as exc:
        column = exc.offset or 1
        raise _located(what, text, exc.msg, exc.lineno or 1, column) from None
    try:
        return _Builder(text, what, symbols, tuple(fields), tuple(names)).build(tree.body)
    except (TypeError, ValueError) as exc:
        if isinstance(exc, LawExpressionError):
            raise
        raise LawExpressionError(f"{what} {text!r}: sympy cannot build it ({exc})") from None


def _numeric(expr):
    """``expr`` with the functions lambdify prints badly replaced by :data:`_NUMPY` ones."""
    law_max, law_min, law_step = _numpy_functions()
    expr = expr.replace(sympy.DiracDelta, lambda *a: sympy.Integer(0))  # derivative a.e.
    expr = expr.replace(sympy.Heaviside, lambda *a: law_step(a[0]))
    return expr.replace(sympy.Max, law_max).replace(sympy.Min, law_min)


@functools.lru_cache(maxsize=256)
def _compiled(text: str, fields: tuple[str, ...], parameters: tuple[str, ...], what: str,
              names: tuple[str, ...]):
    """(expression, symbolic fields, used parameters, value function, {field: derivative})."""
    expr = parse_law(text, fields=fields, parameters=parameters, what=what, names=names)
    free = {s.name for s in expr.free_symbols}
    used_fields = tuple(f for f in fields if f in free)
    used_params = tuple(sorted(free - set(used_fields)))
    args = [sympy.Symbol(n, real=True) for n in used_fields + used_params]
    modules = [_NUMPY, "numpy"]

    def compile_(e):
        return sympy.lambdify(args, _numeric(e), modules=modules, cse=True)

    derivatives = {}
    for f in used_fields:
        d = sympy.diff(expr, sympy.Symbol(f, real=True))
        if d.has(sympy.Derivative, sympy.Subs):
            raise LawExpressionError(f"{what} {text!r}: sympy cannot differentiate it with "
                                     f"respect to {f} ({d})")
        derivatives[f] = compile_(d)
    return expr, used_fields, used_params, compile_(expr), derivatives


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
    return arrays of their broadcast shape.
    """

    def __init__(self, text: str, *, fields: tuple[str, ...], parameters: Mapping[str, float],
                 what: str = "law", names: tuple[str, ...] = ()):
        self.text = text.strip() if isinstance(text, str) else text
        self.fields = tuple(fields)
        self.what = what
        expr, self._symbolic_fields, used, self._value, self._derivatives = _compiled(
            self.text, self.fields, tuple(sorted(parameters)), what, tuple(names))
        self.expression = expr
        self._parameters = tuple(float(parameters[name]) for name in used)
        exact = expr.xreplace({sympy.Symbol(n, real=True): sympy.Rational(float(parameters[n]))
                               for n in used})
        if exact.has(sympy.zoo, sympy.nan, sympy.oo, -sympy.oo):
            raise LawExpressionError(
                f"{what} {self.text!r} is undefined at the parameter values "
                + ", ".join(f"{n}={parameters[n]!r}" for n in used) + f" (it becomes {exact})")
        names = {s.name for s in exact.free_symbols}
        self.arguments = tuple(f for f in self._symbolic_fields if f in names)
        self.constant = not self.arguments
        self.constant_value = self._constant(exact) if self.constant else None

    def _constant(self, exact) -> float:
        try:
            value = float(exact)
        except TypeError:
            raise LawExpressionError(f"{self.what} {self.text!r} is the constant {exact}, "
                                     "not a real number") from None
        if not np.isfinite(value):
            raise LawExpressionError(f"{self.what} {self.text!r} is the constant {value}")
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

    def value(self, *args, **fields) -> np.ndarray:
        """The law's value at the given fields."""
        shape, inputs = self._inputs(args, fields)
        if self.constant:
            return np.full(shape, self.constant_value)
        return _shaped(self._value(*inputs), shape)

    def derivative(self, name: str, *args, **fields) -> np.ndarray:
        """d law / d ``name`` at the given fields (0 for a field it does not contain)."""
        if name not in self.fields:
            raise ValueError(f"{self.what} {self.text!r} has no field {name!r}; "
                             f"its fields: {', '.join(self.fields)}")
        shape, inputs = self._inputs(args, fields)
        if name not in self.arguments:
            return np.zeros(shape)
        return _shaped(self._derivatives[name](*inputs), shape)

    def __repr__(self):
        return f"LawExpression({self.text!r}, fields={self.fields})"
