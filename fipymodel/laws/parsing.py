"""Parsing a law text: its syntax tree checked and built into a sympy expression, never eval.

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
derivative of more than
:data:`~fipymodel.laws.law_vocabulary.MAX_DERIVATIVE_NODES` (20 000) parts is
refused too (:mod:`fipymodel.laws.expression`).  Each part is built through the
:class:`~fipymodel.laws.guard.Guard` (:mod:`fipymodel.laws.guard`).

Names are bound in this order: the fields the law may depend on, then the
parameters (both as plain real sympy Symbols, so ``gamma``, ``beta``, ``S``,
``N``, ``E``, ``I`` stay symbols), then the constant ``pi``.  Any other name
is an error that lists the allowed symbols and functions; a field the caller
cannot supply (``p`` in a viscosity law) is an error naming the field.  A
call is always the function: with a parameter called ``exp``, ``exp*exp(J)``
is that parameter times the exponential.
"""

from __future__ import annotations

import ast

import numpy as np

from fipymodel.laws.guard import Guard, Refused, bad_atoms, bad_part, lattice
from fipymodel.laws.law_vocabulary import (BUDGET, CONSTANTS, COORDINATES, FIELDS, FUNCTIONS,
                                           MAX_ARGUMENTS, MAX_DEPTH, MAX_LENGTH, MAX_NODES,
                                           TARGETS, VARIADIC, LawExpressionError, located, quote,
                                           shown, sympy)

__all__ = ["parse_law"]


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
            raise LawExpressionError(f"{what} {quote(text)} has more than {MAX_NODES} parts "
                                     f"(numbers, names, operations, calls); {BUDGET}")
        if depth > MAX_DEPTH:
            line = getattr(node, "lineno", 1)
            source = text.splitlines()[line - 1] if text.splitlines() else text
            column = len(source.encode()[:node.col_offset].decode(errors="ignore")) + 1
            raise located(what, text, f"nested more than {MAX_DEPTH} levels deep; {BUDGET}",
                           line, column)
        kind = _chain(node)
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.expr):
                same = kind is not None and _chain(child) == kind
                stack.append((child, depth if same else depth + 1))


class _Builder:
    """The sympy expression of an AST, node by node (a whitelist), through a :class:`Guard`."""

    def __init__(self, text: str, what: str, symbols: dict, fields: tuple[str, ...],
                 names: tuple[str, ...]):
        self.text, self.what, self.symbols, self.fields = text, what, symbols, fields
        self.names = names
        self.guard = Guard()

    def fail(self, node: ast.AST, problem: str) -> LawExpressionError:
        line = getattr(node, "lineno", 1)
        source = self.text.splitlines()[line - 1] if self.text.splitlines() else self.text
        # col_offset counts UTF-8 bytes: back to characters
        offset = node.value.end_col_offset if isinstance(node, ast.Attribute) else node.col_offset
        column = len(source.encode()[:offset].decode(errors="ignore")) + 1
        return located(self.what, self.text, problem, line, column)

    def segment(self, node: ast.AST) -> str:
        return quote(ast.get_source_segment(self.text, node) or "")

    def make(self, node: ast.AST, func, args):
        """``func(*args)`` for the part ``node`` of the text, refused naming that part if it
        leaves the float range or is infinite, undefined or complex."""
        try:
            result = self.guard.apply(func, args)
        except Refused as exc:
            raise self.fail(node, f"{self.segment(node)} {exc.problem}; change this part "
                                  "of the law") from None
        bad = bad_part(result)
        if bad is not None:
            raise self.fail(node, f"{self.segment(node)} {bad_atoms()[bad]}; a law must be "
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
        raise self.fail(node, f"{words} {quote(segment)} is not allowed in a law (only "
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
        except Refused as exc:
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
        target = TARGETS[name]
        if target == "sqrt":
            return self.make(node, sympy.Pow, (args[0], sympy.Rational(1, 2)))
        if target == "Heaviside":
            return self.make(node, sympy.Heaviside, (args[0], sympy.Integer(0)))
        if target in ("Max", "Min"):
            return self.make(node, lattice()[target == "Min"], args)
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
        raise LawExpressionError(f"{what} {quote(text)} is too long ({len(text)} characters); "
                                 f"{BUDGET}")
    clash = sorted(set(fields) & set(parameters))
    if clash:
        raise LawExpressionError(f"{what} {quote(text)}: parameter {clash[0]!r} has the name "
                                 f"of a field of the law ({', '.join(fields)})")
    symbols = {name: sympy.Symbol(name, real=True) for name in (*fields, *parameters)}
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as exc:
        column = exc.offset or 1
        raise located(what, text, exc.msg, exc.lineno or 1, column) from None
    except (RecursionError, MemoryError):
        raise LawExpressionError(f"{what} {quote(text)} is nested too deeply for Python's "
                                 f"parser; {BUDGET}") from None
    _check_budget(tree, text, what)
    try:
        expr = _Builder(text, what, symbols, tuple(fields), tuple(names)).build(tree.body)
    except (TypeError, ValueError) as exc:
        if isinstance(exc, LawExpressionError):
            raise
        raise LawExpressionError(f"{what} {quote(text)}: sympy cannot build it ({exc})") from None
    bad = bad_part(expr, depth=None)
    if bad is not None:
        raise LawExpressionError(f"{what} {quote(text)} {bad_atoms()[bad]} (it is "
                                 f"{shown(expr)}); a law must be real and finite")
    return expr
