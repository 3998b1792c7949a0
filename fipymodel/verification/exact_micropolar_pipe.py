"""Eringen's micropolar pipe: Hagen-Poiseuille flow of the micropolar medium (docs/model.md
sections 9 and 13).

A straight pipe of radius R (the half section 0 <= r <= R of ``geometry =
"axisymmetric"``), constant viscosity eta, Stokes, fully developed: v_r = 0, v_z(r),
omega(r) and p = p0 z / H, driven by S = g + p0 / H.  In the code's form (omega is minus
the azimuthal microrotation, so every equation keeps its plane form) the axial momentum
and the spin balance are

    (eta + kappa) (1/r) (r v_z')' - kappa (1/r) (r omega)' = S
    gamma (omega'' + omega' / r - omega / r^2) + kappa (v_z' - 2 omega) = 0

(the radial momentum holds with p = p(z) and omega = omega(r)).  The first integrates,
regular on the axis, to (eta + kappa) v_z' = kappa omega + S r / 2; put into the second,

    omega'' + omega' / r - omega / r^2 - N^2 omega = -kappa S r / (2 gamma (eta + kappa)),
    N^2 = kappa (2 eta + kappa) / (gamma (eta + kappa))       (as in the plane channel),

whose solution regular on the axis (I_1, not K_1) with omega(R) = 0 and v_z(R) = 0 is

    omega = S / (2 (2 eta + kappa)) * ( r - R I1(N r) / I1(N R) )
    v_z   = -S (R^2 - r^2) / (2 (2 eta + kappa))
            - S kappa R (I0(N r) - I0(N R)) / (2 N (eta + kappa) (2 eta + kappa) I1(N R))

(I0' = I1), and the volume flow through the full turn, Q = -2 pi int_0^R v_z r dr (the
outflow rate, > 0 for S > 0; int_0^R r I0(N r) dr = R I1(N R) / N):

    Q = pi S R^4 / (4 (2 eta + kappa))
        + pi S kappa R^2 / (N (eta + kappa) (2 eta + kappa)) * (1/N - R I0(N R) / (2 I1(N R)))

As kappa -> 0 it is Hagen-Poiseuille, v_z = -S (R^2 - r^2) / (4 eta), Q = pi S R^4 / (8 eta);
the plane channel's solution (``exact.micropolar_channel``) has sinh, cosh for I1, I0 and
no factor 1/2.  Scene: ``channel-micropolar`` with ``geometry = "axisymmetric"``
(kappa = eta0 = 1, gamma = 1/24: N = 6, N R = 3).
"""

from __future__ import annotations

import numpy as np

__all__ = ["micropolar_pipe", "micropolar_pipe_flow_rate", "micropolar_pipe_residuals",
           "spin_number"]


def spin_number(*, eta: float, kappa: float, gamma: float) -> float:
    """N = sqrt(kappa (2 eta + kappa) / (gamma (eta + kappa))): 1/N is the spin layer."""
    return float(np.sqrt(kappa * (2 * eta + kappa) / (gamma * (eta + kappa))))


def micropolar_pipe(r, *, S: float, eta: float, kappa: float, gamma: float, R: float = 0.5):
    """``(v_z, omega)`` of the fully developed micropolar pipe flow at the radii ``r``
    (0 <= r <= R; walls v_z = omega = 0 at r = R, regular on the axis); ``S = g + p0/H``."""
    from scipy.special import i0, i1
    r = np.asarray(r, dtype=float)
    N = spin_number(eta=eta, kappa=kappa, gamma=gamma)
    omega = S / (2 * (2 * eta + kappa)) * (r - R * i1(N * r) / i1(N * R))
    vz = (-S * (R ** 2 - r ** 2) / (2 * (2 * eta + kappa))
          - S * kappa * R * (i0(N * r) - i0(N * R))
          / (2 * N * (eta + kappa) * (2 * eta + kappa) * i1(N * R)))
    return vz, omega


def micropolar_pipe_flow_rate(*, S: float, eta: float, kappa: float, gamma: float,
                              R: float = 0.5) -> float:
    """The full turn's volume flow out of the pipe, -2 pi int_0^R v_z r dr."""
    from scipy.special import i0, i1
    N = spin_number(eta=eta, kappa=kappa, gamma=gamma)
    return float(np.pi * S * R ** 4 / (4 * (2 * eta + kappa))
                 + np.pi * S * kappa * R ** 2 / (N * (eta + kappa) * (2 * eta + kappa))
                 * (1 / N - R * i0(N * R) / (2 * i1(N * R))))


def micropolar_pipe_residuals(*, digits: int = 30, samples: int = 3, seed: int = 1) -> dict:
    """The exact solution put back into its equations (sympy, symbolically where sympy
    simplifies to 0, else evaluated to ``digits`` digits at random r, eta, kappa, gamma):
    the largest |residual| of the axial momentum, the spin balance and the wall and axis
    conditions, each relative to S (a check of the formulas above)."""
    import sympy as sp
    r, R, S, eta, kappa, gamma = sp.symbols("r R S eta kappa gamma", positive=True)
    N = sp.sqrt(kappa * (2 * eta + kappa) / (gamma * (eta + kappa)))
    omega = S / (2 * (2 * eta + kappa)) * (r - R * sp.besseli(1, N * r) / sp.besseli(1, N * R))
    vz = (-S * (R ** 2 - r ** 2) / (2 * (2 * eta + kappa))
          - S * kappa * R * (sp.besseli(0, N * r) - sp.besseli(0, N * R))
          / (2 * N * (eta + kappa) * (2 * eta + kappa) * sp.besseli(1, N * R)))
    momentum = (eta + kappa) * sp.diff(r * sp.diff(vz, r), r) / r \
        - kappa * sp.diff(r * omega, r) / r - S
    spin = gamma * (sp.diff(omega, r, 2) + sp.diff(omega, r) / r - omega / r ** 2) \
        + kappa * (sp.diff(vz, r) - 2 * omega)
    flow = -2 * sp.pi * sp.integrate(sp.expand(vz * r), (r, 0, R))
    rng = np.random.default_rng(seed)
    out = {"momentum": 0.0, "spin": 0.0, "wall": 0.0, "axis_omega": 0.0, "flow_rate": 0.0}
    for _ in range(samples):
        e, k, g = (sp.Float(str(x), digits) for x in
                   (0.5 + rng.random(), 0.05 + 2 * rng.random(), 0.005 + 0.2 * rng.random()))
        values = {R: sp.Float("0.5", digits), S: sp.Float("0.907", digits),
                  eta: e, kappa: k, gamma: g}
        point = {**values, r: sp.Float(str(0.5 * rng.random()), digits)}
        out["momentum"] = max(out["momentum"], abs(float(momentum.subs(point).evalf(digits))))
        out["spin"] = max(out["spin"], abs(float(spin.subs(point).evalf(digits))))
        wall = {**values, r: values[R]}
        out["wall"] = max(out["wall"], abs(float(vz.subs(wall).evalf(digits))),
                          abs(float(omega.subs(wall).evalf(digits))))
        axis = {**values, r: sp.Integer(0)}
        out["axis_omega"] = max(out["axis_omega"], abs(float(omega.subs(axis).evalf(digits))))
        numeric = micropolar_pipe_flow_rate(S=0.907, eta=float(e), kappa=float(k),
                                            gamma=float(g), R=0.5)
        exact_flow = float(flow.subs(values).evalf(digits))
        out["flow_rate"] = max(out["flow_rate"], abs(numeric - exact_flow) / abs(exact_flow))
    return {k: v / (0.907 if k != "flow_rate" else 1.0) for k, v in out.items()}
