"""Production laws chi(J, p) of the microinertia balance (docs/model.md 2 and 11, paper eq. 1.10).

A law is a built-in name, an expression text in J, p and the scene's
parameters (``laws/expression.py``: symbolic derivatives), or a Python
callable ``law(J, p) -> chi`` on numpy arrays (derivatives by differences).
The built-in names are named expressions (:data:`PRODUCTION_LAWS`); a name
takes precedence over an expression of the same spelling:

``compression-only`` (default): -alpha*Max(p, 0)*(J - 1); keeps 1 <= J <= J0.
``literal`` (paper eq. 1.10):   -alpha*p*(J - 1); under tension (p < 0) J grows.

A law must return finite values for finite J and p: a NaN or inf raises
:class:`LawError`, which names the law.  Nothing is known of the J range of
a law that is not a built-in name (``user``): the J bounds are not projected.

Every law gives what the balance needs of it: its linearisation about the
current J, ``chi ~ -s J + c`` with ``s >= 0`` (the decreasing part, implicit
in a linear J solve), the increasing part ``g = max(d chi / dJ, 0)`` that
``c`` keeps explicit (the Newton rows carry it: d chi / dJ = -s + g), and
d chi / dp.  The built-in texts are also written in numpy (:data:`PRODUCTION_FORMS`),
the same floats without importing sympy.
"""

from __future__ import annotations

from typing import Callable, Mapping

import numpy as np

from fipymodel.laws.expression import LawExpression
from fipymodel.laws.numpy_form import NumpyForm

__all__ = ["ExpressionProduction", "LawError", "ProductionLaw", "PRODUCTION_FIELDS",
           "PRODUCTION_FORMS", "PRODUCTION_LAWS", "production_law"]

#: the built-in laws: name -> expression
PRODUCTION_LAWS = {
    "compression-only": "-alpha*Max(p, 0)*(J - 1)",
    "literal": "-alpha*p*(J - 1)",
}
#: the built-in laws in numpy (law text -> form), written as the compiled texts compute
#: them: they bind without sympy (:mod:`fipymodel.laws.numpy_form`)
PRODUCTION_FORMS = {
    PRODUCTION_LAWS["compression-only"]: NumpyForm(
        ("J", "p"), ("alpha",), lambda J, p, alpha: -alpha*(J - 1)*np.maximum(p, 0),
        {"J": lambda J, p, alpha: -alpha*np.maximum(p, 0),
         "p": lambda J, p, alpha: -alpha*(J - 1)*np.heaviside(p, 0.0)},
        lambda alpha: alpha != 0),
    PRODUCTION_LAWS["literal"]: NumpyForm(
        ("J", "p"), ("alpha",), lambda J, p, alpha: -p*alpha*(J - 1),
        {"J": lambda J, p, alpha: -p*alpha, "p": lambda J, p, alpha: -alpha*(J - 1)},
        lambda alpha: alpha != 0),
}
#: the fields the microinertia balance supplies to its production law
PRODUCTION_FIELDS = ("J", "p")


class LawError(FloatingPointError):
    """A law returned NaN or inf (its value or a derivative) for finite arguments."""

    def __init__(self, law_name: str, value: float, J: float, p: float, quantity: str = ""):
        self.law_name = law_name
        what = f" for {quantity}" if quantity else ""
        super().__init__(
            f"production law {law_name!r} returned {value}{what} at J={J:.6g}, p={p:.6g}; "
            "a law chi(J, p) must return finite values for every finite J and p")


def _checked(name: str, values: np.ndarray, J, p, quantity: str = "") -> np.ndarray:
    """``values``, or LawError at the first non-finite value where J and p are finite."""
    bad = ~np.isfinite(values) & np.isfinite(J) & np.isfinite(p)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise LawError(name, float(values.flat[i]), float(np.broadcast_to(J, bad.shape).flat[i]),
                       float(np.broadcast_to(p, bad.shape).flat[i]), quantity)
    return values


class ProductionLaw:
    """A production law with its parameters bound: its linearisation and derivatives."""

    #: True when the discrete J stays at or below the inflow value J0
    keeps_J_below_inflow: bool = False
    #: True for a law that is not a built-in name (nothing is known of its J range)
    user: bool = False

    def __init__(self, name: str, formula: str, alpha: float):
        self.name = name
        self.formula = formula
        self.alpha = float(alpha)

    def linearised(self, J: np.ndarray, p: np.ndarray):
        """``(s, c, g)``: chi ~ -s J + c about ``J`` with s >= 0, and g = max(d chi/dJ, 0)."""
        raise NotImplementedError

    def dchi_dp(self, J: np.ndarray, p: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    @staticmethod
    def split(chi: np.ndarray, slope: np.ndarray, J: np.ndarray):
        """``(s, c, g)`` of chi and its slope d chi / dJ at J."""
        s = np.maximum(-slope, 0.0)
        return s, chi + s * J, np.maximum(slope, 0.0)

    def __repr__(self):
        return f"{type(self).__name__}({self.name!r}: {self.formula})"


class ExpressionProduction(ProductionLaw):
    """A law given as an expression chi(J, p), with symbolic derivatives."""

    def __init__(self, name: str, text: str, *, parameters: Mapping[str, float],
                 user: bool, keeps_J_below_inflow: bool = False):
        self.expression = law = LawExpression(text, fields=PRODUCTION_FIELDS,
                                              parameters=parameters, what="production law",
                                              names=tuple(PRODUCTION_LAWS),
                                              form=PRODUCTION_FORMS.get(text.strip()
                                                                        if isinstance(text, str)
                                                                        else None))
        super().__init__(name, f"chi = {law.text}", parameters.get("alpha", 0.0))
        self.text = law.text
        self.user = bool(user)
        self.keeps_J_below_inflow = bool(keeps_J_below_inflow)

    def __call__(self, J, p) -> np.ndarray:
        return _checked(self.name, self.expression.value(J, p), J, p)

    def linearised(self, J, p):
        chi = self(J, p)
        slope = _checked(self.name, self.expression.derivative("J", J, p), J, p, "d chi/dJ")
        return self.split(chi, slope, J)

    def dchi_dp(self, J, p):
        return _checked(self.name, self.expression.derivative("p", J, p), J, p, "d chi/dp")


class UserProduction(ProductionLaw):
    """A callable chi(J, p), checked for finite values, differentiated by differences."""

    user = True

    def __init__(self, function: Callable):
        super().__init__(getattr(function, "__name__", "user"), "user law chi(J, p), linearised",
                         alpha=0.0)
        self.function = function

    def __call__(self, J, p) -> np.ndarray:
        chi = np.broadcast_to(np.asarray(self.function(J, p), dtype=float), np.shape(J))
        return _checked(self.name, chi, J, p)

    def linearised(self, J, p):
        chi = self(J, p)
        eps = 1e-7 * np.maximum(np.abs(J), 1.0)
        return self.split(chi, (self(J + eps, p) - chi) / eps, J)

    def dchi_dp(self, J, p):
        eps = 1e-7 * np.maximum(np.abs(p), 1.0)
        return (self(J, p + eps) - self(J, p - eps)) / (2 * eps)


def production_law(law, *, alpha: float,
                   parameters: Mapping[str, float] | None = None) -> ProductionLaw:
    """Bind a law (a name from ``PRODUCTION_LAWS``, an expression text in J
    and p, or a callable chi(J, p)) to ``alpha`` and ``parameters`` (every
    numeric scene parameter, by name; ``alpha`` takes precedence)."""
    if callable(law):
        return UserProduction(law)
    bound = {**(parameters or {}), "alpha": float(alpha)}
    builtin = law in PRODUCTION_LAWS
    return ExpressionProduction(law, PRODUCTION_LAWS.get(law, law), parameters=bound,
                                user=not builtin,
                                keeps_J_below_inflow=builtin and law == "compression-only")
