"""Laws as expressions: a text in named symbols, parsed without eval, compiled once.

A law text such as ``"eta0 + (eta_star - eta0)*exp(-lam*(J - 1))"`` is read
with :func:`ast.parse` and built into a sympy expression node by node (never
Python's ``eval``).  Allowed: numbers, names, ``+ - * / **``, unary ``-`` and
``+``, and calls of :data:`FUNCTIONS`; anything else (attribute access,
subscripts, keywords, lambdas, comprehensions, comparisons, ...) is refused
with :class:`LawExpressionError`, naming what and where (column).

A text has a budget, each limit named when it is exceeded: at most
:data:`MAX_LENGTH` (10 000) characters, :data:`MAX_NODES` (5000) parts
(numbers, names, operations and calls) and :data:`MAX_DEPTH` (40) levels of
nesting, where a chain of ``+`` and ``-`` (a sum of 1000 terms), a chain of
``*`` and ``/`` or a run of signs counts as one level (``J`` inside 39 calls is
40 levels; a limit of Python's parser, such as 200 nested parentheses, is
reported in its words).  Chains are built flat
(one sympy ``Add`` or ``Mul``), so no law reaches Python's recursion limit;
``Max`` and ``Min`` take at most :data:`MAX_ARGUMENTS` (64) arguments, and a
derivative of more than :data:`MAX_DERIVATIVE_NODES` (20 000) parts is
refused too.

A law's numbers stay within floats.  Every part of a law without a symbol is also
evaluated in floats as it is built, and refused if it leaves the float range
(about 1.8e308: ``exp(exp(exp(exp(1))))``, ``10**400``), before sympy would
compute it; an exact power whose value would have more than
:data:`MAX_POWER_DIGITS` (12 000) digits is refused the same way
(``10**-9**9``), so no construction runs unbounded.  A part that is infinite or
undefined (``log(0)``, ``0**-1``: sympy's ``zoo``, ``nan``) or complex
(``sqrt(-1)``, ``log(-2)``, ``(-1)**J``: a negative number to a power that is
not an integer) is refused naming that part.  The same checks run when the
parameter values are bound (below), on the law and on its derivatives.

Names are bound in this order: the fields the law may depend on, then the
parameters (both as plain real sympy Symbols, so ``gamma``, ``beta``, ``S``,
``N``, ``E``, ``I`` stay symbols), then the constant ``pi``.  Any other name
is an error that lists the allowed symbols and functions; a field the caller
cannot supply (``p`` in a viscosity law) is an error naming the field.  A
call is always the function: with a parameter called ``exp``, ``exp*exp(J)``
is that parameter times the exponential.

``Max`` and ``Min`` are built as sympy functions ``law_max`` and ``law_min`` of
this module, which collapse exact numbers and repeated arguments but compare
nothing symbolic (sympy's own compare their arguments pairwise under
assumptions: 32 s for a Max of 16 powers of J).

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
"""

from __future__ import annotations

import ast
import functools
import math
from typing import Mapping

import numpy as np

from fipymodel.parameter import ParameterError

__all__ = ["FIELDS", "FUNCTIONS", "LawExpression", "LawExpressionError", "MAX_ARGUMENTS",
           "MAX_DEPTH", "MAX_DERIVATIVE_NODES", "MAX_LENGTH", "MAX_NODES", "MAX_POWER_DIGITS",
           "parse_law"]



class _LazySympy:
    """sympy, imported on first use: only laws declared as text need it, so
    ``import fipymodel`` does not pay for it (about 0.4 s)."""

    def __getattr__(self, name):
        import sympy as module
        return getattr(module, name)


sympy = _LazySympy()


def _sympy_function(name: str):
    return lambda *args: getattr(sympy, name)(*args)


#: the sympy function each name a law may call stands for
_TARGETS = {"exp": "exp", "log": "log", "sqrt": "sqrt", "sin": "sin", "cos": "cos",
            "tan": "tan", "sinh": "sinh", "cosh": "cosh", "tanh": "tanh", "Abs": "Abs",
            "abs": "Abs", "Max": "Max", "max": "Max", "Min": "Min", "min": "Min",
            "Heaviside": "Heaviside"}
#: the functions a law may call, by the name it is written with
FUNCTIONS = {**{name: _sympy_function(target) for name, target in _TARGETS.items()
                if name != "Heaviside"},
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

#: the budget of a law text: characters, parts (numbers, names, operations, calls) and
#: levels of nesting (a chain of + and -, of * and /, or a run of signs is one level)
MAX_LENGTH = 10_000
MAX_NODES = 5_000
MAX_DEPTH = 40
#: the most arguments of Max and Min (each derivative holds the others: n**2 parts)
MAX_ARGUMENTS = 64
#: the most parts a derivative of a law may have
MAX_DERIVATIVE_NODES = 20_000
#: the most digits of an exact power sympy is let compute (c**e of a number c)
MAX_POWER_DIGITS = 12_000
#: exact numbers longer than this (digits) are compiled as their float
_PRINTED_DIGITS = 4_000
#: floats end at 2**1024 (about 1.8e308)
_FLOAT_BITS = 1024
_LOG10_2 = math.log10(2.0)

#: numpy versions of what lambdify would print badly (any number of Max/Min
#: arguments; Heaviside 0 at 0, like the built-in compression-only law)
_NUMPY = {"law_max": lambda *a: functools.reduce(np.maximum, a),
          "law_min": lambda *a: functools.reduce(np.minimum, a),
          "law_step": lambda x: np.heaviside(x, 0.0)}


@functools.cache
def _numpy_functions():
    """The sympy functions that lambdify prints as the :data:`_NUMPY` ones: max, min, step."""
    return (*_lattice(), sympy.Function("law_step"))


@functools.cache
def _lattice():
    """Max and Min of a law as sympy functions that compare nothing symbolic.

    sympy's own Max and Min compare their arguments pairwise under assumptions
    (32 s for Max of 16 powers of J); these collapse only exact numbers (and
    repeated arguments), and are evaluated by :data:`_NUMPY`'s law_max and law_min.
    The derivative with respect to an argument is Heaviside(arg - max of the others)
    (Heaviside(min of the others - arg)), as sympy's.
    """
    from sympy.core.logic import fuzzy_and

    def lattice(name, pick, step):
        def eval(cls, *args):
            if len(args) == 1:
                return args[0]
            numbers = [a for a in args if a.is_Rational]
            rest = list(dict.fromkeys(a for a in args if not a.is_Rational))
            new = rest + ([pick(numbers)] if numbers else [])
            if len(new) == 1:
                return new[0]
            return cls(*new) if len(new) < len(args) else None

        def fdiff(self, argindex=1):
            others = self.args[:argindex - 1] + self.args[argindex:]
            return sympy.Heaviside(step(self.args[argindex - 1], self.func(*others)))

        def evalf(self, prec):
            values = [a.evalf(prec) for a in self.args]
            return pick(values) if all(v.is_Number and v.is_real for v in values) else None

        def is_real(self):
            return fuzzy_and(a.is_extended_real for a in self.args)

        return type(name, (sympy.Function,), {
            "eval": classmethod(eval), "fdiff": fdiff, "_eval_evalf": evalf,
            "_eval_is_extended_real": is_real, "__module__": __name__})

    return (lattice("law_max", max, lambda a, rest: a - rest),
            lattice("law_min", min, lambda a, rest: rest - a))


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
_BUDGET = (f"a law may have at most {MAX_LENGTH} characters, {MAX_NODES} parts (numbers, "
           f"names, operations, calls) and {MAX_DEPTH} levels of nesting (a chain of + and -, "
           "of * and /, or a run of signs counts once)")


class LawExpressionError(ParameterError):
    """A law text that cannot be parsed, names what is not allowed, or fails on its parameters."""


class _Refused(Exception):
    """A part of a law that cannot be built: ``problem`` reads after the part's name."""

    def __init__(self, problem: str):
        super().__init__(problem)
        self.problem = problem
        #: the part refused (set where it is known)
        self.part = ""


def _quote(text: str) -> str:
    """``repr(text)``, shortened in the middle if long."""
    if len(text) <= 100:
        return repr(text)
    return repr(f"{text[:60]} ... {text[-30:]}")


def _shown(expr) -> str:
    """A sympy expression as text, shortened if long (and never failing on a long number)."""
    try:
        text = str(expr)
    except ValueError:                   # an integer beyond Python's str limit
        return "(an expression with a number too long to print)"
    return text if len(text) <= 80 else f"{text[:50]} ... {text[-20:]}"


def _located(what: str, text: str, problem: str, line: int, column: int) -> LawExpressionError:
    """The error of ``problem`` at ``column`` (1-based) of ``text``, with the line and a caret
    (a window of the line around the column if it is long)."""
    lines = text.splitlines()
    shown = lines[line - 1] if lines and 0 < line <= len(lines) else text
    where = f"column {column}" if "\n" not in text else f"line {line}, column {column}"
    caret = max(column - 1, 0)
    if len(shown) > 100:
        start = max(caret - 40, 0)
        window = shown[start:start + 80]
        prefix = "..." if start else ""
        shown = prefix + window + ("..." if start + 80 < len(shown) else "")
        caret = caret - start + len(prefix)
    return LawExpressionError(f"{what} {_quote(text)}, {where}: {problem}\n    {shown}\n"
                              f"    {' ' * caret}^")


@functools.cache
def _floats():
    """float versions of the sympy functions a law's constant parts may contain."""
    def heaviside(x, at_zero=0.0):
        return 1.0 if x > 0 else 0.0 if x < 0 else at_zero

    return {sympy.Add: lambda *a: math.fsum(a), sympy.Mul: lambda *a: math.prod(a),
            sympy.Pow: math.pow, sympy.exp: math.exp, sympy.log: math.log,
            sympy.sin: math.sin, sympy.cos: math.cos, sympy.tan: math.tan,
            sympy.sinh: math.sinh, sympy.cosh: math.cosh, sympy.tanh: math.tanh,
            sympy.Abs: abs, sympy.Max: max, sympy.Min: min, _lattice()[0]: max,
            _lattice()[1]: min, sympy.Heaviside: heaviside,
            sympy.sign: lambda x: float((x > 0) - (x < 0))}


@functools.cache
def _bad_atoms():
    """sympy's infinities, nan and the imaginary unit, with what they say of a law."""
    return {sympy.zoo: "is infinite (sympy's complex infinity: a log of 0, a division by 0 or "
                       "0 to a negative power)",
            sympy.nan: "is undefined (nan)",
            sympy.oo: "is infinite", -sympy.oo: "is infinite",
            sympy.I: "is complex, not real (a square root or log of a negative number, or a "
                     "negative number to a power that is not an integer)"}


def _bad_part(expr, depth: int | None = 3):
    """The first infinity, nan or I within ``depth`` levels of ``expr`` (all if None)."""
    bad = _bad_atoms()
    stack = [(expr, 0)]
    while stack:
        node, level = stack.pop()
        if node in bad:
            return node
        if depth is None or level < depth:
            stack.extend((a, level + 1) for a in node.args)
    return None


class _Guard:
    """Builds sympy nodes so that no number leaves the float range or grows without bound.

    :meth:`info` is the float value (None with a symbol, or if not real) and the
    decimal digits of the longest exact number of an expression, computed once
    per node; :meth:`apply` checks a power (and an exp, which sympy may turn into
    one) before sympy computes it, and the float value of what it built.
    """

    def __init__(self):
        self.cache = {}

    def info(self, expr) -> tuple[float | None, float]:
        cache = self.cache
        if expr in cache:
            return cache[expr]
        stack = [(expr, False)]
        while stack:
            node, ready = stack.pop()
            if node in cache:
                continue
            if ready or not node.args:
                cache[node] = self._evaluate(node)
            else:
                stack.append((node, True))
                stack.extend((a, False) for a in node.args if a not in cache)
        return cache[expr]

    def _evaluate(self, node):
        if node.is_Rational:
            p, q = int(node.p), int(node.q)
            digits = math.log10(max(abs(p), q))
            try:
                return p / q, digits
            except OverflowError:
                raise _Refused("is beyond the float range (floats end at about 1.8e308)") from None
        if node.is_Float or node.is_NumberSymbol:
            value = float(node)
            if not math.isfinite(value):
                raise _Refused("is beyond the float range (floats end at about 1.8e308)")
            return value, 0.0
        if not node.args:
            return None, 0.0                # a symbol, I, zoo, nan, oo
        parts = [self.cache[a] for a in node.args]
        digits = max(d for _, d in parts)
        values = [v for v, _ in parts]
        function = _floats().get(node.func)
        if function is None or any(v is None for v in values):
            return None, digits
        try:
            value = function(*values)
        except OverflowError:
            raise _Refused("is beyond the float range (floats end at about 1.8e308)") from None
        except (ValueError, ZeroDivisionError, TypeError):
            return None, digits              # not real, or infinite: sympy says which
        if isinstance(value, complex):
            return None, digits
        if not math.isfinite(value):
            raise _Refused("is beyond the float range (floats end at about 1.8e308)")
        return float(value), digits

    def check_power(self, base, exponent):
        """Refuse ``base**exponent`` if complex, beyond floats, or too long an exact number."""
        b, _ = self.info(base)
        e, _ = self.info(exponent)
        if b is not None and b < 0 and not exponent.is_Integer:
            what = ("the square root of a negative number" if exponent == sympy.S.Half
                    else "a negative number to a power that is not an integer")
            raise _Refused(f"is {what}: its values are complex, not real")
        if e is None:
            return                           # a symbolic exponent: sympy computes nothing
        factors = [base] if b is not None else sympy.Mul.make_args(base)
        for factor in factors:               # the numbers sympy raises to the power
            value, digits = self.info(factor)
            if value is None or factor in (sympy.S.Zero, sympy.S.One, sympy.S.NegativeOne):
                continue
            # (a float 1.0 or 0.0 may stand for 1 + 1e-300 or 1e-400: the digits decide)
            if value:
                magnitude = e * math.log10(abs(value))
            elif factor.is_Rational:
                magnitude = e * (math.log10(abs(int(factor.p))) - math.log10(int(factor.q)))
            else:
                magnitude = -math.inf if e > 0 else math.inf
            about = f"1e{magnitude:.0f}" if abs(magnitude) < 1e6 else f"10**({magnitude:.4g})"
            if magnitude > _FLOAT_BITS * _LOG10_2:
                raise _Refused(f"is beyond the float range (about {about}; floats end at "
                               "1.8e308)")
            if abs(e) * digits > MAX_POWER_DIGITS:
                raise _Refused(f"would be an exact number of about {abs(e) * digits:.4g} "
                               f"digits (at most {MAX_POWER_DIGITS}; its value is about "
                               f"{about})")

    def check_exp(self, argument):
        """exp(c*log(x)) is x**c to sympy: check those powers first."""
        for term in sympy.Add.make_args(argument):
            factors = sympy.Mul.make_args(term)
            logs = [f for f in factors if isinstance(f, sympy.log)]
            if len(logs) == 1:
                coefficient = sympy.Mul(*[f for f in factors if f is not logs[0]])
                self.check_power(logs[0].args[0], coefficient)

    def apply(self, func, args):
        """``func(*args)``, checked before (powers) and after (its float value)."""
        if func is sympy.Pow:
            self.check_power(*args)
        elif func is sympy.exp:
            self.check_exp(args[0])
        result = func(*args)
        self.info(result)
        return result

    def rebuild(self, expr, replace: dict):
        """``expr`` with the symbols of ``replace`` replaced, node by node through :meth:`apply`
        (iterative: no recursion, whatever the depth)."""
        done = {}
        stack = [(expr, False)]
        while stack:
            node, ready = stack.pop()
            if node in done:
                continue
            if node in replace:
                done[node] = replace[node]
                self.info(done[node])
            elif not node.args:
                done[node] = node
            elif not ready:
                stack.append((node, True))
                stack.extend((a, False) for a in node.args if a not in done)
            else:
                args = [done[a] for a in node.args]
                if all(a is b for a, b in zip(args, node.args)):
                    done[node] = node
                    continue
                try:
                    done[node] = self.apply(node.func, args)
                except _Refused as exc:
                    exc.part = exc.part or _shown(node)
                    raise
        return done[expr]


def _chain(node: ast.AST) -> str | None:
    """The kind of chain ``node`` continues: a sum, a product or a run of signs (or None)."""
    if isinstance(node, ast.BinOp):
        if isinstance(node.op, (ast.Add, ast.Sub)):
            return "sum"
        if isinstance(node.op, (ast.Mult, ast.Div)):
            return "product"
    elif isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        return "signs"
    return None


def _check_budget(tree: ast.Expression, text: str, what: str):
    """Refuse a tree of more than MAX_NODES parts or MAX_DEPTH levels (iteratively)."""
    count = 0
    stack = [(tree.body, 1)]
    while stack:
        node, depth = stack.pop()
        count += 1
        if count > MAX_NODES:
            raise LawExpressionError(f"{what} {_quote(text)} has more than {MAX_NODES} parts "
                                     f"(numbers, names, operations, calls); {_BUDGET}")
        if depth > MAX_DEPTH:
            line = getattr(node, "lineno", 1)
            source = text.splitlines()[line - 1] if text.splitlines() else text
            column = len(source.encode()[:node.col_offset].decode(errors="ignore")) + 1
            raise _located(what, text, f"nested more than {MAX_DEPTH} levels deep; {_BUDGET}",
                           line, column)
        kind = _chain(node)
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.expr):
                same = kind is not None and _chain(child) == kind
                stack.append((child, depth if same else depth + 1))


class _Builder:
    """The sympy expression of an AST, node by node (a whitelist), through a :class:`_Guard`."""

    def __init__(self, text: str, what: str, symbols: dict, fields: tuple[str, ...],
                 names: tuple[str, ...]):
        self.text, self.what, self.symbols, self.fields = text, what, symbols, fields
        self.names = names
        self.guard = _Guard()

    def fail(self, node: ast.AST, problem: str) -> LawExpressionError:
        line = getattr(node, "lineno", 1)
        source = self.text.splitlines()[line - 1] if self.text.splitlines() else self.text
        # col_offset counts UTF-8 bytes: back to characters
        offset = node.value.end_col_offset if isinstance(node, ast.Attribute) else node.col_offset
        column = len(source.encode()[:offset].decode(errors="ignore")) + 1
        return _located(self.what, self.text, problem, line, column)

    def segment(self, node: ast.AST) -> str:
        return _quote(ast.get_source_segment(self.text, node) or "")

    def make(self, node: ast.AST, func, args):
        """``func(*args)`` for the part ``node`` of the text, refused naming that part if it
        leaves the float range or is infinite, undefined or complex."""
        try:
            result = self.guard.apply(func, args)
        except _Refused as exc:
            raise self.fail(node, f"{self.segment(node)} {exc.problem}; change this part "
                                  "of the law") from None
        bad = _bad_part(result)
        if bad is not None:
            raise self.fail(node, f"{self.segment(node)} {_bad_atoms()[bad]}; a law must be "
                                  "real and finite: change this part")
        return result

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
        raise self.fail(node, f"{words} {_quote(segment)} is not allowed in a law (only "
                              "numbers, symbols, + - * / **, and calls of "
                              + ", ".join(FUNCTIONS) + ")")

    def number(self, node: ast.Constant):
        value = node.value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(node, f"the constant {value!r} is not a number")
        if isinstance(value, float) and not np.isfinite(value):
            raise self.fail(node, f"the number {ast.get_source_segment(self.text, node)} "
                                  "is not finite")
        # exact: a float's binary value as a rational, printed exactly by lambdify
        number = sympy.Integer(value) if isinstance(value, int) else sympy.Rational(value)
        try:
            self.guard.info(number)
        except _Refused as exc:
            raise self.fail(node, f"the number {self.segment(node)} {exc.problem}") from None
        return number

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
                                  f"{self.segment(node)} is not allowed (allowed: + - * / **)")
        kind = _chain(node)
        if kind is not None:
            return self.chain(node, kind)
        base, exponent = self.build(node.left), self.build(node.right)
        return self.make(node, sympy.Pow, (base, exponent))

    def chain(self, node: ast.BinOp, kind: str):
        """A sum (or product) of any length as one sympy Add (Mul): the operands are
        collected iteratively, each negated (inverted) as often as it is subtracted
        (divided by)."""
        ops, inverse = ((ast.Add, ast.Sub), ast.Sub) if kind == "sum" else ((ast.Mult, ast.Div),
                                                                             ast.Div)
        operands = []                        # (inverted, operand, the operation inverting it)
        stack = [(node, False, node)]
        while stack:
            part, inverted, owner = stack.pop()
            if isinstance(part, ast.BinOp) and isinstance(part.op, ops):
                flips = isinstance(part.op, inverse)
                stack.append((part.right, inverted ^ flips, part if flips else owner))
                stack.append((part.left, inverted, owner))
            else:
                operands.append((inverted, part, owner))
        terms = []
        for inverted, part, owner in operands:
            term = self.build(part)
            if inverted and kind == "sum":
                term = self.make(owner, sympy.Mul, (sympy.S.NegativeOne, term))
            elif inverted:
                if term == 0:
                    raise self.fail(owner, "division by zero")
                term = self.make(owner, sympy.Pow, (term, sympy.S.NegativeOne))
            terms.append(term)
        return self.make(node, sympy.Add if kind == "sum" else sympy.Mul, terms)

    def unary(self, node: ast.UnaryOp):
        if not isinstance(node.op, (ast.USub, ast.UAdd)):
            raise self.fail(node, f"the unary operator {type(node.op).__name__} is not allowed "
                                  "(allowed: - and +)")
        negative, operand = False, node
        while _chain(operand) == "signs":    # a run of signs, iteratively
            negative ^= isinstance(operand.op, ast.USub)
            operand = operand.operand
        value = self.build(operand)
        return self.make(node, sympy.Mul, (sympy.S.NegativeOne, value)) if negative else value

    def call(self, node: ast.Call):
        func = node.func
        if not isinstance(func, ast.Name):
            if type(func) in _REFUSED:
                self.build(func)             # refused with its own words (attribute access, ...)
            raise self.fail(node, f"only a function name can be called, not "
                                  f"{self.segment(func)}")
        name = func.id
        if name not in FUNCTIONS:
            if name in self.symbols:
                raise self.fail(func, f"{name!r} is a symbol, not a function")
            raise self.fail(func, f"unknown function {name!r}; allowed functions: "
                                  f"{', '.join(FUNCTIONS)}")
        if node.keywords:
            raise self.fail(node.keywords[0], f"keyword argument "
                                              f"{node.keywords[0].arg or '**'!r} of {name} "
                                              "is not allowed")
        if (name in VARIADIC and not 1 <= len(node.args) <= MAX_ARGUMENTS) or (
                name not in VARIADIC and len(node.args) != 1):
            wanted = (f"from 1 to {MAX_ARGUMENTS} arguments" if name in VARIADIC
                      else "exactly one argument")
            raise self.fail(node, f"{name} takes {wanted}, got {len(node.args)}")
        args = [self.build(a) for a in node.args]
        target = _TARGETS[name]
        if target == "sqrt":
            return self.make(node, sympy.Pow, (args[0], sympy.Rational(1, 2)))
        if target == "Heaviside":
            return self.make(node, sympy.Heaviside, (args[0], sympy.Integer(0)))
        if target in ("Max", "Min"):
            return self.make(node, _lattice()[target == "Min"], args)
        return self.make(node, getattr(sympy, target), args)


def parse_law(text: str, *, fields: tuple[str, ...], parameters, what: str = "law",
              names: tuple[str, ...] = ()):
    """The sympy expression of ``text`` in real Symbols named ``fields`` and
    ``parameters`` (names); LawExpressionError naming the problem (and, for
    an unknown symbol, the built-in law ``names``)."""
    if not isinstance(text, str) or not text.strip():
        raise LawExpressionError(f"{what} {text!r} must be a non-empty expression text")
    text = text.strip()
    if len(text) > MAX_LENGTH:
        raise LawExpressionError(f"{what} {_quote(text)} is too long ({len(text)} characters); "
                                 f"{_BUDGET}")
    clash = sorted(set(fields) & set(parameters))
    if clash:
        raise LawExpressionError(f"{what} {_quote(text)}: parameter {clash[0]!r} has the name "
                                 f"of a field of the law ({', '.join(fields)})")
    symbols = {name: sympy.Symbol(name, real=True) for name in (*fields, *parameters)}
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as exc:
        column = exc.offset or 1
        raise _located(what, text, exc.msg, exc.lineno or 1, column) from None
    except (RecursionError, MemoryError):
        raise LawExpressionError(f"{what} {_quote(text)} is nested too deeply for Python's "
                                 f"parser; {_BUDGET}") from None
    _check_budget(tree, text, what)
    try:
        expr = _Builder(text, what, symbols, tuple(fields), tuple(names)).build(tree.body)
    except (TypeError, ValueError) as exc:
        if isinstance(exc, LawExpressionError):
            raise
        raise LawExpressionError(f"{what} {_quote(text)}: sympy cannot build it ({exc})") from None
    bad = _bad_part(expr, depth=None)
    if bad is not None:
        raise LawExpressionError(f"{what} {_quote(text)} {_bad_atoms()[bad]} (it is "
                                 f"{_shown(expr)}); a law must be real and finite")
    return expr


def _numeric(expr):
    """``expr`` with the functions lambdify prints badly replaced by :data:`_NUMPY` ones,
    and exact numbers too long to print replaced by their float (the value Python
    would compute from them)."""
    law_max, law_min, law_step = _numpy_functions()
    long = {a: sympy.Rational(int(a.p) / int(a.q)) for a in expr.atoms(sympy.Rational)
            if max(int(a.p).bit_length(), int(a.q).bit_length()) * _LOG10_2 > _PRINTED_DIGITS}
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
        raise LawExpressionError(f"{what} {_quote(text)} is nested too deeply for sympy; "
                                 f"{_BUDGET}") from None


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

    guard = _Guard()
    derivatives, expressions = {}, {}
    for f in used_fields:
        d = sympy.diff(expr, sympy.Symbol(f, real=True))
        if d.has(sympy.Derivative, sympy.Subs):
            raise LawExpressionError(f"{what} {_quote(text)}: sympy cannot differentiate it "
                                     f"with respect to {f} ({_shown(d)})")
        if _parts(d, MAX_DERIVATIVE_NODES) > MAX_DERIVATIVE_NODES:
            raise LawExpressionError(f"{what} {_quote(text)}: its derivative with respect to "
                                     f"{f} has more than {MAX_DERIVATIVE_NODES} parts; "
                                     "write a simpler law")
        try:
            guard.info(d)
        except _Refused as exc:
            raise LawExpressionError(f"{what} {_quote(text)}: a part of its derivative with "
                                     f"respect to {f} {exc.problem}") from None
        bad = _bad_part(d, depth=None)
        if bad is not None:
            raise LawExpressionError(f"{what} {_quote(text)}: its derivative with respect to "
                                     f"{f} {_bad_atoms()[bad]} (it is {_shown(d)}); a law must "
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
    shown = ", ".join(f"{n}={v!r}" for n, v in zip(used, values))
    for name, value in zip(used, values):
        if not math.isfinite(value):
            raise LawExpressionError(f"{what} {_quote(text)}: parameter {name}={value!r} is "
                                     "not finite")
    replace = {sympy.Symbol(n, real=True): sympy.Rational(v) for n, v in zip(used, values)}
    guard = _Guard()

    def bind(e, part):
        try:
            exact = guard.rebuild(e, replace)
        except _Refused as exc:
            raise LawExpressionError(f"{what} {_quote(text)} at the parameter values {shown}: "
                                     f"{exc.part or part} {exc.problem}") from None
        bad = _bad_part(exact, depth=None)
        if bad is None:
            return exact
        if bad is sympy.I:
            raise LawExpressionError(f"{what} {_quote(text)}: {part} is complex, not real, at the "
                                     f"parameter values {shown} (it becomes {_shown(exact)})")
        raise LawExpressionError(f"{what} {_quote(text)}: {part} is undefined at the parameter "
                                 f"values {shown} (it becomes {_shown(exact)})")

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
    return arrays of their broadcast shape.
    """

    def __init__(self, text: str, *, fields: tuple[str, ...], parameters: Mapping[str, float],
                 what: str = "law", names: tuple[str, ...] = ()):
        self.text = text.strip() if isinstance(text, str) else text
        self.fields = tuple(fields)
        self.what = what
        key = (self.text, self.fields, tuple(sorted(parameters)), what, tuple(names))
        expr, self._symbolic_fields, used, self._value, self._derivatives, _ = _compiled(*key)
        self.expression = expr
        values = tuple(float(parameters[name]) for name in used)
        exact, self.arguments = _bound(*key, values)
        # numpy scalars: numpy's arithmetic (no Python OverflowError) for the parameters
        self._parameters = tuple(np.float64(v) for v in values)
        self.constant = not self.arguments
        self.constant_value = self._constant(exact) if self.constant else None

    def _constant(self, exact) -> float:
        try:
            value = float(exact)
        except (TypeError, ValueError, OverflowError):
            raise LawExpressionError(f"{self.what} {_quote(self.text)} is the constant "
                                     f"{_shown(exact)}, not a real number") from None
        if not np.isfinite(value):
            raise LawExpressionError(f"{self.what} {_quote(self.text)} is the constant {value}")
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
                raise LawExpressionError(f"{self.what} {_quote(self.text)} cannot be evaluated"
                                         f"{quantity} ({exc})") from None
        if np.iscomplexobj(out):
            raise LawExpressionError(f"{self.what} {_quote(self.text)} gave complex values"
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
