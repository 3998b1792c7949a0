"""A manufactured solution of the compressible medium on the open funnel
(docs/model.md section 15): mass, momentum and J per unit mass, all solved.

    div(rho v) = 0
    0 = -grad p + div[eta (grad v + grad v^T) + lambda (div v) I] - rho g e_y + f
    div(rho J v) = rho chi,     chi = chi_m(x, y) + R (J_m - J)
    rho = exp(p / K) (1 + delta (J0 - J) / (J0 - 1)),  eta = J,  lambda = zeta - 2 eta / 3

The mass flux comes from a stream function, rho v = curl psi = (psi_y, -psi_x),
so div(rho v) = 0 exactly and the mass balance needs no source; the velocity
is v = curl(psi) / rho(p_m, J_m).  The flow lives in a core |x| < r0 = L0
(s = 1 - x^2 / r0^2, zero beyond, so every wall face carries v = 0 and no
flux of J):

    psi = Q [Phi(x) - B r0^2 s^(k+1) q(y) / (2 (k+1))],   Phi' = s^k,
    rho v = -Q (B r0^2 s^(k+1) q'(y) / (2 (k+1)),  s^k (1 + B x q(y)))
    p_m = P0 q(y) + A sin(pi y)^3 cos(pi x),   J_m = J0 - (1 - q(y)) (a + b cos(pi x))
    q(y) = y - sin(2 pi y) / (2 pi)       (q' = q'' = 0 at y = 0, H = 1)

The pressure level.  rho depends on p, so the level of p is part of the
answer, not a gauge: a closed box would fix it by the multiplier's zero mean
of p over the cells (MEAN_PRESSURE in balances/flow.py), which the exact p
meets only up to its mean over each grid's staircase mask, and a closed box
refuses a transported J (no inflow).  Here the funnel's inlet and outlet are
open: p = p0 = P0 on the inlet and p = 0 on the outlet are the exact p's
values there (q(0) = 0, q(1) = 1, sin(0) = sin(pi) = 0), so the discrete
problem carries the exact pressure level and the pressure is measured as it
is, not mean-free.  The inflow density (the law at p0, J0) is the exact
rho on the inlet (J_m = J0 there), and J = J0 is its inflow value.  The open
faces' other conditions are zero normal gradients (dv/dn = 0, and the cell
value of J, eta, rho and lambda div v on them): at y = 0, 1 the first
y-derivatives of rho v, p and J vanish, and m_x and the second y-derivatives
of m_y, p and J (q, sin^3), so dv/dn = 0 holds exactly, div v = (rho v) .
grad(1/rho) has a zero y-derivative too, and the one-sided face values are
second order.

The body force f and chi_m = (rho v) . grad J_m / rho are derived
symbolically (sympy).  Stokes (inertia off), gravity on (the weight rho g).
J is convected with the van Leer deferred correction.

Measured (tests/test_compressible_mms.py): the face density rho_f is upwinded
(balances/density.py), an O(h) error of the mass fluxes, so every field is first
order in the limit (pressure and rho 1.19, 1.17 from n = 40 to 80); with rho_f the
face average the same problem is second order (2.0 for v, p, J and rho to n = 80).
"""

from __future__ import annotations

import functools
import time

import numpy as np

from fipymodel.model import Model
from fipymodel.runner import solve_steady
from fipymodel.scenes.scene import scene
from fipymodel.solvers.sequencing import interpolate_state
from fipymodel.verification.manufactured import (identity_law, on_cells, on_faces,
                                                 stress_divergence)

__all__ = ["compressible_errors", "compressible_fields", "compressible_model",
           "compressible_study", "BULK_ZETA", "CORE", "CORE_POWER", "J0", "K", "DELTA", "P0",
           "ZETA", "RELAXATION", "GRAVITY"]

#: the core's smoothness s^k, the inflow J0, the compaction modulus K, the packing gain
#: delta, the bulk viscosity zeta, chi's relaxation rate R and gravity g
CORE_POWER, J0, K, DELTA, ZETA, RELAXATION, GRAVITY = 5, 2.0, 3.0, 0.3, 0.0, 1.0, 1.0
#: the bulk viscosity of the case with one: lambda = zeta - 2 J / 3 in [0.67, 1.2]
#: (zeta = 1 would make lambda nearly vanish, -0.33 to 0.2, and test little)
BULK_ZETA = 2.0
#: the through-flow Q, the stream function's y-dependent part B, the inlet pressure
#: P0, the pressure's x-dependent part A and J's drop (a + b cos(pi x)) to the outlet
THROUGH, STREAM_B, P0, PRESSURE_A, J_A, J_B = 1.0, 2.0, 1.0, 0.3, 0.5, 0.3
#: the funnel's outlet half-width L0, also the core's radius r0
CORE = 0.4


def _core(f, r0: float):
    """``f`` inside the core |x| < r0, 0 beyond (the core flow's support)."""
    return lambda x, y: np.where(np.abs(x) < r0, f(np.clip(x, -r0, r0), y), 0.0)


def compressible_fields(r0: float, k: int = CORE_POWER, j0: float = J0):
    """The symbols (x, y), the core's mass flux (m_x, m_y) and the exact p, J as sympy
    expressions."""
    import sympy as sp
    X, Y = sp.symbols("x y")
    r0, q0, b, p0, pa, ja, jb, j0 = (sp.nsimplify(c) for c in
                                     (r0, THROUGH, STREAM_B, P0, PRESSURE_A, J_A, J_B, j0))
    s = 1 - X ** 2 / r0 ** 2
    q = Y - sp.sin(2 * sp.pi * Y) / (2 * sp.pi)
    psi = q0 * (sp.integrate(s ** k, (X, 0, X)) - b * r0 ** 2 * s ** (k + 1) * q / (2 * (k + 1)))
    m = (sp.diff(psi, Y), -sp.diff(psi, X))
    P = p0 * q + pa * sp.sin(sp.pi * Y) ** 3 * sp.cos(sp.pi * X)
    J = j0 - (1 - q) * (ja + jb * sp.cos(sp.pi * X))
    return (X, Y), m, P, J


@functools.lru_cache(maxsize=16)
def _fields(r0: float, kc: float, delta: float, zeta: float, g: float, j0: float,
            bulk: bool, per_mass: bool):
    """The exact (vx, vy, p, J, rho), the force (fx, fy) and chi_m as numpy callables;
    ``bulk = False`` derives f without grad(lambda div v), ``per_mass = False`` chi_m
    as a source per unit volume ((rho v) . grad J_m), both to show the check fails."""
    import sympy as sp
    (X, Y), (mx, my), P, J = compressible_fields(r0, j0=j0)
    xs = (X, Y)
    rho = sp.exp(P / kc) * (1 + delta * (j0 - J) / (j0 - 1))
    vel = (mx / rho, my / rho)
    eta = J
    lam = zeta - sp.Rational(2, 3) * eta
    div_v = sp.diff(vel[0], X) + sp.diff(vel[1], Y)
    stress = stress_divergence(eta, vel, xs)
    core = [-stress[i] - (sp.diff(lam * div_v, xs[i]) if bulk else 0) for i in range(2)]
    body = [sp.diff(P, X), sp.diff(P, Y) + rho * g]
    transport = (mx * sp.diff(J, X) + my * sp.diff(J, Y)) / (rho if per_mass else 1)
    num = lambda e: sp.lambdify(xs, e, "numpy")
    cut = lambda e: _core(num(e), r0)
    force = [lambda x, y, b=num(b), c=cut(c): b(x, y) + 0 * x + c(x, y)
             for b, c in zip(body, core)]
    exact = [cut(vel[0]), cut(vel[1]), num(P), num(J), num(rho)]
    return exact, force, cut(transport)


def compressible_model(n: int, *, K: float = K, delta: float = DELTA, zeta: float = ZETA,
                       g: float = GRAVITY, rate: float = RELAXATION, scheme: str = "tvd",
                       bulk: bool = True, per_mass: bool = True, scene_zeta: float | None = None,
                       face_density: str = "central", **model_extras):
    """The manufactured problem's Model on the open funnel (core radius r0 = L0) and the
    exact (vx, vy, p, J, rho): chi(J, p) = chi_m + R (J_m - J) at the cell centres;
    ``bulk``, ``per_mass``: see :func:`_fields`; ``scene_zeta``: the bulk viscosity the
    scene solves with (default ``zeta``, the one f is derived with); ``face_density``: the
    scene's."""
    base = scene("funnel-newtonian", L0=CORE, allow_inexact_grid=True)
    exact, force, transport = _fields(base.L0, float(K), float(delta), float(zeta), float(g),
                                      J0, bool(bulk), bool(per_mass))
    fu, fw, fp, fJ, _ = exact
    holder = {}

    def chi(J, p):
        """chi_m + R (J_m - J) at the cell centres."""
        x, y = holder["centres"]
        return transport(x, y) + rate * (fJ(x, y) - J)

    sc = base.replace(n=n, viscosity=identity_law, g=float(g), grinding=chi, J0=J0,
                      p0=float(fp(0.0, base.H)), scheme=scheme, solver="coupled",
                      compressible=True, K=float(K), delta=float(delta), face_density=face_density,
                      zeta=float(zeta if scene_zeta is None else scene_zeta),
                      grid_sequencing=False)            # chi knows the centres of one grid
    model = Model(sc, body_force=on_cells(lambda x, y: np.array([f(x, y) for f in force])),
                  wall_velocity=on_faces(lambda x, y: np.array([fu(x, y), fw(x, y)])),
                  **model_extras)
    holder["centres"] = tuple(np.asarray(c) for c in model.grid.mesh.cellCenters)
    return model, exact


def compressible_errors(n: int, start=None, **options) -> dict:
    """Relative L2 errors at the cell centres of velocity, pressure (its level fixed by
    the open faces: measured as it is), J and rho; the solve's reason, residuals,
    iterations and wall time, and ``solution``: (model, state), from which a finer
    grid may ``start`` (interpolated: grid sequencing by hand, as chi knows the
    centres of one grid)."""
    model, (fu, fw, fp, fJ, frho) = compressible_model(n, **options)
    first = None if start is None else interpolate_state(start[0], start[1], model)
    t0 = time.perf_counter()
    state, info = solve_steady(model, first)
    wall = time.perf_counter() - t0
    x, y = (np.asarray(c) for c in model.grid.mesh.cellCenters)
    ue, we = fu(x, y), fw(x, y)
    ev = float(np.sqrt(np.sum((state["vx"] - ue) ** 2 + (state["vy"] - we) ** 2)
                       / np.sum(ue ** 2 + we ** 2)))
    rho = model.flow.medium.rho(state)
    return {"velocity": ev, "pressure": _relative(state["p"], fp(x, y)),
            "J": _relative(state["J"], fJ(x, y)), "rho": _relative(rho, frho(x, y)),
            "wall_time_s": wall, "reason": info.reason, "residuals": dict(info.residuals),
            "iterations": info.iterations, "solution": (model, state)}


def _relative(a: np.ndarray, e: np.ndarray) -> float:
    """||a - e|| / ||e|| over the cells."""
    return float(np.sqrt(np.sum((a - e) ** 2) / np.sum(e ** 2)))


def compressible_study(ns, start=None, **options) -> list[dict]:
    """:func:`compressible_errors` on the grids ``ns`` (increasing), each started from
    the previous one's solution, the first from ``start`` (a (model, state); None: rest)."""
    out = []
    for n in ns:
        out.append(compressible_errors(n, start=start, **options))
        start = out[-1]["solution"]
    return out
