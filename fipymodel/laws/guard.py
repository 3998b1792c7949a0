"""The guard of a law's symbolic results: no number leaves the floats or grows unbounded.

A law's numbers stay within floats.  Every part of a law without a symbol is also
evaluated in floats as it is built, and refused if it leaves the float range
(about 1.8e308: ``exp(exp(exp(exp(1))))``, ``10**400``), before sympy would
compute it; an exact power whose value would have more than
:data:`~fipymodel.laws.law_vocabulary.MAX_POWER_DIGITS` (12 000) digits is refused the same way
(``10**-9**9``), so no construction runs unbounded.  A part that is infinite or
undefined (``log(0)``, ``0**-1``: sympy's ``zoo``, ``nan``) or complex
(``sqrt(-1)``, ``log(-2)``, ``(-1)**J``: a negative number to a power that is
not an integer) is refused naming that part.  The same checks run when the
parameter values are bound (:mod:`fipymodel.laws.expression`), on the law and on
its derivatives.

``Max`` and ``Min`` are built as sympy functions ``law_max`` and ``law_min`` of
this module, which collapse exact numbers and repeated arguments but compare
nothing symbolic (sympy's own compare their arguments pairwise under
assumptions: 32 s for a Max of 16 powers of J).
"""

from __future__ import annotations

import functools
import math

from fipymodel.laws.law_vocabulary import MAX_POWER_DIGITS, shown, sympy

__all__ = ["Guard", "LOG10_2", "Refused", "bad_atoms", "bad_part", "lattice"]

#: floats end at 2**1024 (about 1.8e308)
_FLOAT_BITS = 1024
LOG10_2 = math.log10(2.0)


@functools.cache
def lattice():
    """Max and Min of a law as sympy functions that compare nothing symbolic.

    sympy's own Max and Min compare their arguments pairwise under assumptions
    (32 s for Max of 16 powers of J); these collapse only exact numbers (and
    repeated arguments), and are evaluated by the numpy law_max and law_min of
    :mod:`fipymodel.laws.expression`.
    The derivative with respect to an argument is Heaviside(arg - max of the others)
    (Heaviside(min of the others - arg)), as sympy's.
    """
    from sympy.core.logic import fuzzy_and

    def lattice_function(name, pick, step):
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

    return (lattice_function("law_max", max, lambda a, rest: a - rest),
            lattice_function("law_min", min, lambda a, rest: rest - a))


class Refused(Exception):
    """A part of a law that cannot be built: ``problem`` reads after the part's name."""

    def __init__(self, problem: str):
        super().__init__(problem)
        self.problem = problem
        #: the part refused (set where it is known)
        self.part = ""


@functools.cache
def _floats():
    """float versions of the sympy functions a law's constant parts may contain."""
    def heaviside(x, at_zero=0.0):
        return 1.0 if x > 0 else 0.0 if x < 0 else at_zero

    return {sympy.Add: lambda *a: math.fsum(a), sympy.Mul: lambda *a: math.prod(a),
            sympy.Pow: math.pow, sympy.exp: math.exp, sympy.log: math.log,
            sympy.sin: math.sin, sympy.cos: math.cos, sympy.tan: math.tan,
            sympy.sinh: math.sinh, sympy.cosh: math.cosh, sympy.tanh: math.tanh,
            sympy.Abs: abs, sympy.Max: max, sympy.Min: min, lattice()[0]: max,
            lattice()[1]: min, sympy.Heaviside: heaviside,
            sympy.sign: lambda x: float((x > 0) - (x < 0))}


@functools.cache
def bad_atoms():
    """sympy's infinities, nan and the imaginary unit, with what they say of a law."""
    return {sympy.zoo: "is infinite (sympy's complex infinity: a log of 0, a division by 0 or "
                       "0 to a negative power)",
            sympy.nan: "is undefined (nan)",
            sympy.oo: "is infinite", -sympy.oo: "is infinite",
            sympy.I: "is complex, not real (a square root or log of a negative number, or a "
                     "negative number to a power that is not an integer)"}


def bad_part(expr, depth: int | None = 3):
    """The first infinity, nan or I within ``depth`` levels of ``expr`` (all if None)."""
    bad = bad_atoms()
    stack = [(expr, 0)]
    while stack:
        node, level = stack.pop()
        if node in bad:
            return node
        if depth is None or level < depth:
            stack.extend((a, level + 1) for a in node.args)
    return None


class Guard:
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
                raise Refused("is beyond the float range (floats end at about 1.8e308)") from None
        if node.is_Float or node.is_NumberSymbol:
            value = float(node)
            if not math.isfinite(value):
                raise Refused("is beyond the float range (floats end at about 1.8e308)")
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
            raise Refused("is beyond the float range (floats end at about 1.8e308)") from None
        except (ValueError, ZeroDivisionError, TypeError):
            return None, digits              # not real, or infinite: sympy says which
        if isinstance(value, complex):
            return None, digits
        if not math.isfinite(value):
            raise Refused("is beyond the float range (floats end at about 1.8e308)")
        return float(value), digits

    def check_power(self, base, exponent):
        """Refuse ``base**exponent`` if complex, beyond floats, or too long an exact number."""
        b, _ = self.info(base)
        e, _ = self.info(exponent)
        if b is not None and b < 0 and not exponent.is_Integer:
            what = ("the square root of a negative number" if exponent == sympy.S.Half
                    else "a negative number to a power that is not an integer")
            raise Refused(f"is {what}: its values are complex, not real")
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
            if magnitude > _FLOAT_BITS * LOG10_2:
                raise Refused(f"is beyond the float range (about {about}; floats end at "
                               "1.8e308)")
            if abs(e) * digits > MAX_POWER_DIGITS:
                raise Refused(f"would be an exact number of about {abs(e) * digits:.4g} "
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
                except Refused as exc:
                    exc.part = exc.part or shown(node)
                    raise
        return done[expr]
