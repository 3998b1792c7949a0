"""Exact solutions for verification (docs/model.md section 8).

Straight channel of half-width L, constant viscosity eta, pressure p0 on the
inlet (y = H) and 0 on the outlet: p = p0 y / H and the Hagen-Poiseuille
vy(x) of ``fipymodel.exact_profiles.poiseuille_vy`` (re-exported here).

With compression-only grinding and one-way coupling (eta independent of J),
J is constant along each vertical streamline except for the sink:

    J(x, y) = 1 + (J0 - 1) exp(-alpha int_y^H p(s) / |vy(x)| ds)
            = 1 + (J0 - 1) exp(-alpha p0 (H^2 - y^2) / (2 H |vy(x)|)).
"""

from __future__ import annotations

import numpy as np

from fipymodel.exact_profiles import poiseuille_vy

__all__ = ["poiseuille_vy", "characteristic_J"]


def characteristic_J(x, y, *, p0: float, g: float, eta: float, alpha: float, J0: float,
                     L: float = 0.5, H: float = 1.0):
    """J along the streamlines of the Poiseuille channel (one-way coupling)."""
    speed = np.abs(poiseuille_vy(x, p0=p0, g=g, eta=eta, L=L, H=H))
    return 1 + (J0 - 1) * np.exp(-alpha * p0 * (H ** 2 - np.asarray(y) ** 2) / (2 * H * speed))


def micropolar_channel(x, *, S: float, eta: float, kappa: float, gamma: float, L: float = 0.5):
    """Eringen's fully developed micropolar channel flow (docs/model.md section 9):
    ``(vy, omega)`` for S = q + g, walls vy = omega = 0 at x = +-L."""
    x = np.asarray(x, dtype=float)
    N = np.sqrt(kappa * (2 * eta + kappa) / (gamma * (eta + kappa)))
    omega = -S / (2 * eta + kappa) * (L * np.sinh(N * x) / np.sinh(N * L) - x)
    vy = (-S * (L ** 2 - x ** 2) / (2 * eta + kappa)
          - S * kappa * L * (np.cosh(N * x) - np.cosh(N * L))
          / ((eta + kappa) * (2 * eta + kappa) * N * np.sinh(N * L)))
    return vy, omega
