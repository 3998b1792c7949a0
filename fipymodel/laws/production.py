"""Production laws chi(J, p) of the microinertia balance (MODEL.md section 2, paper eq. 1.10).

``compression-only`` (default): chi = -alpha max(p, 0) (J - 1); keeps 1 <= J <= J0.
``literal`` (paper eq. 1.10):   chi = -alpha p (J - 1); under tension (p < 0) J grows.
A user law is a callable ``law(J, p) -> chi`` on numpy arrays; its derivatives
are taken by differences.  It must return finite values for finite J and p:
a NaN or inf raises :class:`LawError`, which names the law.

Every law gives what the balance needs of it: its linearisation about the
current J, ``chi ~ -s J + c`` with ``s >= 0`` (the decreasing part, implicit
in a linear J solve), the increasing part ``g = max(d chi / dJ, 0)`` that
``c`` keeps explicit (the Newton rows carry it: d chi / dJ = -s + g), and
d chi / dp.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

__all__ = ["LawError", "ProductionLaw", "PRODUCTION_LAWS", "production_law"]

PRODUCTION_LAWS = {
    "compression-only": "chi = -alpha max(p, 0) (J - 1)",
    "literal": "chi = -alpha p (J - 1) (paper eq. 1.10)",
}


class LawError(FloatingPointError):
    """A user law returned NaN or inf for finite arguments."""

    def __init__(self, law_name: str, value: float, J: float, p: float):
        self.law_name = law_name
        super().__init__(
            f"production law {law_name!r} returned {value} at J={J:.6g}, p={p:.6g}; "
            "a law chi(J, p) must return finite values for every finite J and p")


class ProductionLaw:
    """A production law with ``alpha`` bound: its linearisation and derivatives."""

    #: True when the discrete J stays at or below the inflow value J0
    keeps_J_below_inflow: bool = False
    #: True for a law given as Python code (nothing is known of its J range)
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

    def __repr__(self):
        return f"ProductionLaw({self.name!r}: {self.formula})"


class CompressionOnly(ProductionLaw):
    keeps_J_below_inflow = True

    def linearised(self, J, p):
        pp = self.alpha * np.maximum(p, 0.0)
        return pp, pp, np.zeros_like(J)

    def dchi_dp(self, J, p):
        return -self.alpha * (p > 0) * (J - 1.0)


class Literal(ProductionLaw):
    def linearised(self, J, p):
        a = self.alpha
        pp, pm = np.maximum(p, 0.0), np.maximum(-p, 0.0)
        return a * pp, a * pp + a * pm * (J - 1.0), a * pm

    def dchi_dp(self, J, p):
        return -self.alpha * (J - 1.0)


class UserProduction(ProductionLaw):
    """A callable chi(J, p), checked for finite values, differentiated by differences."""

    user = True

    def __init__(self, function: Callable):
        super().__init__(getattr(function, "__name__", "user"), "user law chi(J, p), linearised",
                         alpha=0.0)
        self.function = function

    def __call__(self, J, p) -> np.ndarray:
        chi = np.broadcast_to(np.asarray(self.function(J, p), dtype=float), np.shape(J))
        bad = ~np.isfinite(chi) & np.isfinite(J) & np.isfinite(p)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise LawError(self.name, float(chi[i]), float(J[i]), float(p[i]))
        return chi

    def linearised(self, J, p):
        chi = self(J, p)
        eps = 1e-7 * np.maximum(np.abs(J), 1.0)
        slope = (self(J + eps, p) - chi) / eps
        s = np.maximum(-slope, 0.0)
        return s, chi + s * J, np.maximum(slope, 0.0)

    def dchi_dp(self, J, p):
        eps = 1e-7 * np.maximum(np.abs(p), 1.0)
        return (self(J, p + eps) - self(J, p - eps)) / (2 * eps)


def production_law(law, *, alpha: float) -> ProductionLaw:
    """Bind a law (a name from ``PRODUCTION_LAWS`` or a callable chi(J, p)) to ``alpha``."""
    if callable(law):
        return UserProduction(law)
    kinds = {"compression-only": CompressionOnly, "literal": Literal}
    return kinds[law](law, PRODUCTION_LAWS[law], alpha)
