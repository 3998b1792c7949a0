"""Closed-form flow profiles that a result's measures (``output/measures.py``) and the
verification (``verification/exact.py``) both compare with: a floor of their own.

Straight channel of half-width L, constant viscosity eta, pressure p0 on the
inlet (y = H) and 0 on the outlet: q = dp/dy = p0 / H and

    vy(x) = -(q + g) (L^2 - x^2) / (2 eta),   vx = 0.
"""

from __future__ import annotations

import numpy as np

__all__ = ["poiseuille_vy"]


def poiseuille_vy(x, *, p0: float, g: float, eta: float, L: float = 0.5, H: float = 1.0):
    """Plane Hagen-Poiseuille velocity (negative: downward)."""
    q = p0 / H
    return -(q + g) * (L ** 2 - np.asarray(x) ** 2) / (2 * eta)
