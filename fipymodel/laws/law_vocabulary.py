"""What a law text may name, its budget, and how its errors read.

The names a law may use: the functions of :data:`FUNCTIONS` (:data:`VARIADIC`
ones take any number of arguments, the others exactly one), the constant ``pi``
(:data:`CONSTANTS`), and the fields (:data:`FIELDS`) a caller may supply;
:data:`COORDINATES` are never available to a law.  The limits of a law's
budget (``MAX_*``, with :data:`BUDGET` the sentence that names them), the error
:class:`LawExpressionError`, and the helpers that quote a law text, show a
sympy expression and point at a column of the text.  sympy is imported here on
first use (:data:`sympy`), for all the modules of the law language.
"""

from __future__ import annotations

from fipymodel.parameter import ParameterError

__all__ = ["BUDGET", "CONSTANTS", "COORDINATES", "FIELDS", "FUNCTIONS", "LawExpressionError",
           "LawRangeError",
           "MAX_ARGUMENTS", "MAX_DEPTH", "MAX_DERIVATIVE_NODES", "MAX_LENGTH", "MAX_NODES",
           "MAX_POWER_DIGITS", "TARGETS", "VARIADIC", "located", "quote", "shown", "sympy"]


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
TARGETS = {"exp": "exp", "log": "log", "sqrt": "sqrt", "sin": "sin", "cos": "cos",
            "tan": "tan", "sinh": "sinh", "cosh": "cosh", "tanh": "tanh", "Abs": "Abs",
            "abs": "Abs", "Max": "Max", "max": "Max", "Min": "Min", "min": "Min",
            "Heaviside": "Heaviside"}
#: the functions a law may call, by the name it is written with
FUNCTIONS = {**{name: _sympy_function(target) for name, target in TARGETS.items()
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

BUDGET = (f"a law may have at most {MAX_LENGTH} characters, {MAX_NODES} parts (numbers, "
           f"names, operations, calls) and {MAX_DEPTH} levels of nesting (a chain of + and -, "
           "of * and /, or a run of signs counts once)")


class LawExpressionError(ParameterError):
    """A law text that cannot be parsed, names what is not allowed, or fails on its parameters."""


class LawRangeError(FloatingPointError):
    """A law's values left the range its use allows (a viscosity <= 0, a diffusivity < 0);
    ``hint`` says what to fix."""

    hint = "fix the law: its values must stay in the range its use allows"


def quote(text: str) -> str:
    """``repr(text)``, shortened in the middle if long."""
    if len(text) <= 100:
        return repr(text)
    return repr(f"{text[:60]} ... {text[-30:]}")


def shown(expr) -> str:
    """A sympy expression as text, shortened if long (and never failing on a long number)."""
    try:
        text = str(expr)
    except ValueError:                   # an integer beyond Python's str limit
        return "(an expression with a number too long to print)"
    return text if len(text) <= 80 else f"{text[:50]} ... {text[-20:]}"


def located(what: str, text: str, problem: str, line: int, column: int) -> LawExpressionError:
    """The error of ``problem`` at ``column`` (1-based) of ``text``, with the line and a caret
    (a window of the line around the column if it is long)."""
    lines = text.splitlines()
    source = lines[line - 1] if lines and 0 < line <= len(lines) else text
    where = f"column {column}" if "\n" not in text else f"line {line}, column {column}"
    caret = max(column - 1, 0)
    if len(source) > 100:
        start = max(caret - 40, 0)
        window = source[start:start + 80]
        prefix = "..." if start else ""
        source = prefix + window + ("..." if start + 80 < len(source) else "")
        caret = caret - start + len(prefix)
    return LawExpressionError(f"{what} {quote(text)}, {where}: {problem}\n    {source}\n"
                              f"    {' ' * caret}^")
