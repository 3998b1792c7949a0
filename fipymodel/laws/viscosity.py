"""Viscosity laws eta(J) (MODEL.md section 2, paper eq. 2.8).

``exponential``:   eta = eta0 + (eta_star - eta0) exp(-lam (J - 1))
``exponential-width``: eta = eta0 + (eta_star - eta0) exp(-(J - 1) / lam)
                   (lam as the J-width of the transition: the reading under
                   which the paper's "lam = 0" is constant eta0 and a larger
                   lam raises eta and grinds more, as its Figs. 12-14 say)
``constant``:      eta = eta0       (the paper's "constant viscosity" comparisons)
``constant-star``: eta = eta_star   (literal lam = 0 in eq. 2.8)

eta0 is the minimum viscosity (coarse grains, large J), eta_star the maximum
(fully ground, J = J* = 1).  A user law is any callable ``law(J) -> eta``
working on numpy arrays.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

__all__ = ["ViscosityLaw", "viscosity_law", "VISCOSITY_LAWS"]

VISCOSITY_LAWS = {
    "exponential": "eta0 + (eta_star - eta0) exp(-lam (J - 1)) (paper eq. 2.8)",
    "exponential-width": "eta0 + (eta_star - eta0) exp(-(J - 1) / lam) (lam as a J-width)",
    "constant": "eta0 everywhere (the paper's constant-viscosity comparison)",
    "constant-star": "eta_star everywhere (literal lam = 0 in eq. 2.8)",
}


class ViscosityLaw:
    """A named or user-supplied eta(J) with its parameters bound: its value and
    the derivative with respect to each of its ``arguments`` (the fields it
    depends on) that the Newton Jacobian needs."""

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
        """d eta / d name (analytic for the built-in laws, else central differences)."""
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


def viscosity_law(law, *, eta0: float, eta_star: float, lam: float) -> ViscosityLaw:
    """Bind a law (a name from ``VISCOSITY_LAWS`` or a callable) to its parameters."""
    if callable(law):
        return ViscosityLaw(getattr(law, "__name__", "user"), law, False, "user law of J")
    if law == "exponential":
        if lam == 0 or eta_star == eta0:
            return ViscosityLaw(law, lambda J: np.full(np.shape(J), eta_star), True,
                                f"{eta_star} (exponential law with lam*(eta_star-eta0) = 0)")
        return ViscosityLaw(
            law, lambda J: eta0 + (eta_star - eta0) * np.exp(-lam * (np.asarray(J) - 1.0)),
            False, VISCOSITY_LAWS[law],
            derivative=lambda J: -lam * (eta_star - eta0) * np.exp(-lam * (J - 1.0)))
    if law == "exponential-width":      # lam > 0: checked by the scene
        if eta_star == eta0:
            return ViscosityLaw(law, lambda J: np.full(np.shape(J), eta0), True, f"{eta0}")
        return ViscosityLaw(
            law, lambda J: eta0 + (eta_star - eta0) * np.exp(-(np.asarray(J) - 1.0) / lam),
            False, VISCOSITY_LAWS[law],
            derivative=lambda J: -(eta_star - eta0) / lam * np.exp(-(J - 1.0) / lam))
    if law == "constant":
        return ViscosityLaw(law, lambda J: np.full(np.shape(J), eta0), True, f"eta0 = {eta0}")
    if law == "constant-star":
        return ViscosityLaw(law, lambda J: np.full(np.shape(J), eta_star), True,
                            f"eta_star = {eta_star}")
    raise KeyError(law)                 # names are checked by the scene
