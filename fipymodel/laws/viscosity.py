"""Viscosity laws eta(J) (MODEL.md sections 2 and 11, paper eq. 2.8).

A law is a built-in name, an expression text in the fields the balance
supplies (J; T once the energy balance exists) and the scene's parameters,
or a Python callable ``law(J) -> eta`` on numpy arrays.  The built-in names
are named expressions (:data:`VISCOSITY_LAWS`); a name takes precedence
over an expression of the same spelling:

``exponential``:       eta0 + (eta_star - eta0)*exp(-lam*(J - 1))   (paper eq. 2.8)
``exponential-width``: eta0 + (eta_star - eta0)*exp(-(J - 1)/lam)
                       (lam as the J-width of the transition: the reading under
                       which the paper's "lam = 0" is constant eta0 and a larger
                       lam raises eta and grinds more, as its Figs. 12-14 say)
``constant``:          eta0       (the paper's "constant viscosity" comparisons)
``constant-star``:     eta_star   (literal lam = 0 in eq. 2.8)

eta0 is the minimum viscosity (coarse grains, large J), eta_star the maximum
(fully ground, J = J* = 1).  An expression law's derivatives are symbolic
(``laws/expression.py``); a callable's are central differences.  The built-in
texts (and the exponential law with temperature) are also written in numpy
(:data:`VISCOSITY_FORMS`), the same floats without importing sympy.

An expression law that is a constant (at its parameter values) must lie in
:data:`VISCOSITY_RANGE`, [1e-100, 1e100], or it is refused with
:class:`~fipymodel.laws.expression.LawExpressionError` naming the law and its
value when the law is bound, before any solve: zero, negative or non-finite is
no viscosity, and the range keeps a margin inside the values for which the
flow's equations (eta, 1/eta and their products with the fields) stay within
floats (paper scene, n = 10: a constant 1e-200 overflowed in the solve, 1e-150
did not; the ceiling is the floor's mirror).  A law of the fields is checked
on the cells by the flow (a ViscosityError naming the law and the cells).
"""

from __future__ import annotations

from typing import Callable, Mapping

import numpy as np

from fipymodel.laws.expression import LawExpression, LawExpressionError
from fipymodel.laws.law_vocabulary import LawRangeError
from fipymodel.laws.numpy_form import NumpyForm

__all__ = ["ExpressionViscosity", "ViscosityLaw", "VISCOSITY_FIELDS", "THERMAL_FIELDS",
           "VISCOSITY_FORMS", "VISCOSITY_LAWS", "VISCOSITY_RANGE", "ViscosityError",
           "nonpositive_viscosity_message", "thermal_text", "viscosity_law", "with_temperature"]

#: the built-in laws: name -> expression
VISCOSITY_LAWS = {
    "exponential": "eta0 + (eta_star - eta0)*exp(-lam*(J - 1))",
    "exponential-width": "eta0 + (eta_star - eta0)*exp(-(J - 1)/lam)",
    "constant": "eta0",
    "constant-star": "eta_star",
}


def thermal_text(text: str) -> str:
    """The law ``text`` of J as a viscosity of (J, T): ``(text)*exp(-beta*T)``."""
    return f"({text})*exp(-beta*T)"


def _exponential(J, eta0, eta_star, lam):
    """eta0 + (eta_star - eta0) exp(-lam (J - 1)) (paper eq. 2.8)."""
    return eta0 + (-eta0 + eta_star)*np.exp(-lam*(J - 1))


def _width(J, eta0, eta_star, lam):
    """eta0 + (eta_star - eta0) exp(-(J - 1)/lam)."""
    return eta0 + (-eta0 + eta_star)*np.exp((1 - J)/lam)


def _d_width(J, eta0, eta_star, lam):
    """d/dJ of :func:`_width` (1/lam as lam**-1.0, as the compiled text has it)."""
    x0 = lam**(-1.0)
    return -x0*(-eta0 + eta_star)*np.exp(x0*(1 - J))


def _varies(*values) -> bool:
    """J stays in the law: lam and eta_star - eta0 (and beta) are not 0."""
    *factors, eta0, eta_star, lam = values
    return lam != 0 and eta_star != eta0 and all(factors)


#: the built-in laws in numpy (law text -> form; and the exponential law with temperature),
#: written as the compiled texts compute them: they bind without sympy
#: (:mod:`fipymodel.laws.numpy_form`)
VISCOSITY_FORMS = {
    VISCOSITY_LAWS["exponential"]: NumpyForm(
        ("J",), ("eta0", "eta_star", "lam"), _exponential,
        {"J": lambda J, eta0, eta_star, lam: -lam*(-eta0 + eta_star)*np.exp(-lam*(J - 1))},
        _varies),
    VISCOSITY_LAWS["exponential-width"]: NumpyForm(
        ("J",), ("eta0", "eta_star", "lam"), _width, {"J": _d_width}, _varies),
    VISCOSITY_LAWS["constant"]: NumpyForm((), ("eta0",), lambda eta0: eta0),
    VISCOSITY_LAWS["constant-star"]: NumpyForm((), ("eta_star",), lambda eta_star: eta_star),
    thermal_text(VISCOSITY_LAWS["exponential"]): NumpyForm(
        ("J", "T"), ("beta", "eta0", "eta_star", "lam"),
        lambda J, T, beta, eta0, eta_star, lam: (
            (eta0 + (-eta0 + eta_star)*np.exp(-lam*(J - 1)))*np.exp(-T*beta)),
        {"J": lambda J, T, beta, eta0, eta_star, lam: (
            -lam*(-eta0 + eta_star)*np.exp(-T*beta)*np.exp(-lam*(J - 1))),
         "T": lambda J, T, beta, eta0, eta_star, lam: (
            -beta*(eta0 + (-eta0 + eta_star)*np.exp(-lam*(J - 1)))*np.exp(-T*beta))},
        _varies),
}
#: the fields the flow balance supplies to its viscosity law
VISCOSITY_FIELDS = ("J",)
#: ... and with the energy balance
THERMAL_FIELDS = ("J", "T")
#: the values a constant expression law may take (a margin inside the float range)
VISCOSITY_RANGE = (1e-100, 1e100)


class ViscosityError(LawRangeError):
    """The viscosity law gave non-positive or non-finite values."""

    hint = "fix the viscosity law: it must be positive and finite for every J the scene reaches"


class ViscosityLaw:
    """A Python callable eta(J) with the derivative that the Newton Jacobian
    needs with respect to each of its ``arguments`` (the fields it depends on)."""

    #: the fields the law depends on
    arguments: tuple[str, ...] = ("J",)

    def __init__(self, name: str, function: Callable[[np.ndarray], np.ndarray],
                 constant: bool, formula: str, derivative: Callable | None = None):
        self.name = name
        self.function = function
        self.constant = constant
        self.formula = formula
        self._derivative = derivative

    def __call__(self, J) -> np.ndarray:
        return np.asarray(self.function(J), dtype=float)

    def derivative(self, name: str, J) -> np.ndarray:
        """d eta / d name (central differences of the callable)."""
        if name not in self.arguments:
            raise ValueError(f"viscosity law {self.name!r} does not depend on {name!r}")
        J = np.asarray(J, dtype=float)
        if self.constant:
            return np.zeros_like(J)
        if self._derivative is not None:
            return np.asarray(self._derivative(J), dtype=float)
        eps = 1e-6 * np.maximum(np.abs(J), 1.0)
        return (self(J + eps) - self(J - eps)) / (2 * eps)

    def __repr__(self):
        return f"ViscosityLaw({self.name!r}: {self.formula})"


class ExpressionViscosity(ViscosityLaw):
    """A viscosity law given as an expression (a built-in name's or a user's).

    ``text`` is the expression and ``formula`` the same (with its value if
    constant, e.g. ``eta0 = 0.01``); ``arguments`` are the fields
    it contains at these parameter values, and a law with none is
    ``constant``.  A constant law keeps the balance's first field (J) as its
    argument, so that the flow balance, which hands a law its arguments,
    gives it the shape of the field (eta then has one value per cell).
    """

    def __init__(self, name: str, text: str, *, parameters: Mapping[str, float],
                 fields: tuple[str, ...] = VISCOSITY_FIELDS):
        self.expression = law = LawExpression(text, fields=fields, parameters=parameters,
                                              what="viscosity law", names=tuple(VISCOSITY_LAWS),
                                              form=VISCOSITY_FORMS.get(text.strip()
                                                                       if isinstance(text, str)
                                                                       else None))
        if law.constant:
            _check_constant(name, law)
        shown = law.text if not law.constant else f"{law.text} = {law.constant_value:g}"
        super().__init__(name, law.value, law.constant, shown)
        self.text = law.text
        self.fields = law.fields
        self.arguments = law.arguments or law.fields[:1]

    def __call__(self, *args, **fields) -> np.ndarray:
        return self.expression.value(*args, **fields)

    def derivative(self, name: str, *args, **fields) -> np.ndarray:
        """d eta / d name, from the symbolic derivative (0 for a field not in the law)."""
        if name not in self.fields:
            raise ValueError(f"viscosity law {self.name!r} does not depend on {name!r}; "
                             f"its fields: {', '.join(self.fields)}")
        return self.expression.derivative(name, *args, **fields)

    def __repr__(self):
        return f"ExpressionViscosity({self.name!r}: {self.formula})"


def _check_constant(name: str, law: LawExpression):
    """LawExpressionError unless the constant ``law`` is in :data:`VISCOSITY_RANGE`."""
    eta = law.constant_value
    low, high = VISCOSITY_RANGE
    if low <= eta <= high:
        return
    which = repr(name) if name == law.text else f"{name!r} ({law.text})"
    problem = ("a viscosity must be positive" if eta <= 0 else
               f"a viscosity must lie in [{low:g}, {high:g}], where the flow's equations "
               "stay within floats")
    raise LawExpressionError(f"viscosity law {which} is the constant eta = {eta:g}: {problem}; "
                             "change the law or its parameters")


def viscosity_law(law, *, parameters: Mapping[str, float] | None = None,
                  fields: tuple[str, ...] = VISCOSITY_FIELDS, **values: float) -> ViscosityLaw:
    """Bind a law (a name from ``VISCOSITY_LAWS``, an expression text or a
    callable) to its parameters: ``parameters`` (every numeric scene
    parameter, by name) and ``values`` (e.g. ``eta0=0.01``, taking precedence).

    ``fields`` are the fields the balance can supply; an expression that
    names another field, or an unknown symbol, raises
    :class:`~fipymodel.laws.expression.LawExpressionError` naming it.
    """
    if callable(law):
        return ViscosityLaw(getattr(law, "__name__", "user"), law, False, "user law of J")
    bound = {**(parameters or {}), **values}
    text = VISCOSITY_LAWS.get(law, law)
    return ExpressionViscosity(law, text, parameters=bound, fields=tuple(fields))


class _ThermalCallable(ViscosityLaw):
    """A callable law eta(J) times exp(-beta T)."""

    arguments = ("J", "T")

    def __init__(self, law: ViscosityLaw, beta: float):
        super().__init__(law.name, law.function, False, f"({law.formula}) * exp(-beta*T)")
        self.law, self.beta = law, float(beta)

    def __call__(self, J, T) -> np.ndarray:
        return self.law(J) * np.exp(-self.beta * np.asarray(T, dtype=float))

    def derivative(self, name: str, J, T) -> np.ndarray:
        if name == "T":
            return -self.beta * self(J, T)
        return self.law.derivative("J", J) * np.exp(-self.beta * np.asarray(T, dtype=float))


def with_temperature(law: ViscosityLaw, beta: float, parameters: Mapping[str, float]):
    """``law`` as a viscosity of (J, T): ``eta(J) exp(-beta T)`` (MODEL.md section 10),
    unless it names T itself (then it is used as written) or beta = 0."""
    if "T" in law.arguments or not beta:
        return law
    if isinstance(law, ExpressionViscosity):
        return ExpressionViscosity(law.name, thermal_text(law.text),
                                   parameters={**parameters, "beta": beta}, fields=THERMAL_FIELDS)
    return _ThermalCallable(law, beta)


def nonpositive_viscosity_message(law_name: str, eta: np.ndarray, bad: np.ndarray,
                                  centres: np.ndarray, arguments: Mapping[str, np.ndarray],
                                  shown: int = 3) -> str:
    """What a ViscosityError says: the law, how many cells, the first few
    (index, position (x, y), eta) and the range of the law's arguments there."""
    where = np.flatnonzero(bad)
    cells = "; ".join(f"cell {i} at (x, y) = ({centres[0][i]:.4g}, {centres[1][i]:.4g}): "
                      f"eta = {eta[i]:.6g}" for i in where[:shown])
    ranges = ", ".join(f"{name} in [{np.min(np.asarray(v)[where]):.6g}, "
                       f"{np.max(np.asarray(v)[where]):.6g}]"
                       for name, v in arguments.items() if np.size(v) == eta.size)
    return (f"viscosity law {law_name!r} gave non-positive or non-finite eta in {where.size} of "
            f"{eta.size} cells ({cells}{'; ...' if where.size > shown else ''})"
            + (f" at {ranges}" if ranges else "")
            + "; a viscosity law must be positive and finite on the fields it is given")
