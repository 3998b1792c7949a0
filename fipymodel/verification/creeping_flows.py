"""Exact creeping flows towards the apex of a cone and of a plane wedge
(docs/model.md section 13), and the funnel that truncates them.

In polar (wedge) or spherical (cone) coordinates (rho, theta) about the apex,
theta from the axis, the walls at theta = alpha, Stokes flow with constant eta:

    cone  (axisymmetric):  v_rho = A (cos^2 theta - cos^2 alpha) / rho^2,
                           p = p_inf + 2 A eta (3 cos^2 theta - 1) / (3 rho^3)
    wedge (plane):         v_rho = A (cos 2 theta - cos 2 alpha) / rho,
                           p = p_inf + 2 A eta cos(2 theta) / rho^2

(v_theta = 0; A < 0 flows towards the apex).  Each solves its own geometry's
Stokes equations, the cone's with the hoop stress (:func:`stokes_residuals`).

The funnel: ``funnel-newtonian`` with g = 0, eta0 = 1, a wall angle
beta = 90 - alpha degrees and L0 such that the slanted walls fill the
height but for H1 = 1e-3 (below half a cell: no cell centre in the straight
part); the walls meet at the apex (0, -L0 tan beta).  The exact velocity is
prescribed on the inlet (y = H) and outlet (y = 0) cut faces, no slip on the
(stair-step) walls, the domain closed (pressure by its zero mean).  The
midpoint fluxes of the cuts do not cancel exactly; the outlet's velocity is
scaled by their ratio (1 + O(h^2)), as the discrete continuity needs.
"""

from __future__ import annotations

import math
import time
import warnings

import numpy as np

from fipymodel.geometry.shapes import ScalingWarning
from fipymodel.model import Model
from fipymodel.runner import solve_steady
from fipymodel.scenes.scene import scene
from fipymodel.verification.manufactured import flow_errors, stress_divergence
from fipymodel.verification.manufactured_axisymmetric import cylindrical_stress_divergence

__all__ = ["GEOMETRY", "creeping_errors", "creeping_model", "creeping_scene", "exact_flow",
           "stokes_residuals", "ALPHA", "A", "AWAY", "H1"]

#: the geometry each flow is exact in
GEOMETRY = {"cone": "axisymmetric", "wedge": "plane"}
#: the half-angle alpha (degrees), the amplitude A, the straight part's height H1 and the
#: distance from the walls beyond which cells count as "away from the walls"
ALPHA, A, H1, AWAY = 30.0, -1.0, 1e-3, 0.1


def _polar(kind: str, r, z, a, lib=np):
    """``(v_rho / A, (p - p_inf) / (A eta), rho)`` of ``kind`` at (r, z) about the apex
    (0, 0), theta from the +z axis; ``lib``: numpy, or sympy for the symbolic check."""
    rho = lib.sqrt(r ** 2 + z ** 2)
    c2 = z ** 2 / rho ** 2                                        # cos^2 theta
    if kind == "cone":
        return (c2 - lib.cos(a) ** 2) / rho ** 2, 2 * (3 * c2 - 1) / (3 * rho ** 3), rho
    if kind == "wedge":
        return (2 * c2 - 1 - lib.cos(2 * a)) / rho, 2 * (2 * c2 - 1) / rho ** 2, rho
    raise ValueError(f"unknown creeping flow {kind!r}; known: {sorted(GEOMETRY)}")


def stokes_residuals(kind: str, geometry: str | None = None, hoop: bool = True) -> list:
    """The simplified residuals (r, z momentum, continuity) of ``kind``'s exact
    flow in ``geometry``'s Stokes equations (default: its own; ``hoop=False``:
    the axisymmetric ones without the hoop stress): ``[0, 0, 0]`` when it is a solution."""
    import sympy as sp
    geometry = geometry or GEOMETRY[kind]
    R, Z = xs = sp.symbols("r z", positive=True)
    a, amp, eta = sp.symbols("alpha A eta", positive=True)
    v_rho, p, rho = _polar(kind, R, Z, a, sp)
    v = (amp * v_rho * R / rho, amp * v_rho * Z / rho)
    p = amp * eta * p
    if geometry == "axisymmetric":
        stress = cylindrical_stress_divergence(eta, v, xs, hoop)
        div = sp.diff(R * v[0], R) / R + sp.diff(v[1], Z)
    else:
        stress = stress_divergence(eta, v, xs)
        div = sp.diff(v[0], R) + sp.diff(v[1], Z)
    return [sp.simplify(s - sp.diff(p, x)) for s, x in zip(stress, xs)] + [sp.simplify(div)]


def creeping_scene(n: int, geometry: str, *, alpha: float = ALPHA, **changes):
    """The truncated cone or wedge: the funnel of wall angle 90 - alpha whose walls fill
    the unit height (L = H = 1) but for H1, g = 0, eta0 = 1, Stokes."""
    beta = 90.0 - alpha
    L, H = 1.0, 1.0
    L0 = L - (H - H1) / math.tan(math.radians(beta))
    with warnings.catch_warnings():         # alpha g = H / H1 is the grinding's scaling: none here
        warnings.simplefilter("ignore", ScalingWarning)
        return scene("funnel-newtonian", n=n, geometry=geometry, L=L, H=H, L0=L0,
                     wall_angle=beta, g=0.0, allow_inexact_grid=True, **changes)


def exact_flow(kind: str, sc, amplitude: float = A):
    """``(vx, vy, p)`` of ``kind`` as numpy callables of (x, y) in ``sc``'s funnel (apex
    where its walls meet, alpha from its wall angle, eta = eta0, p_inf = 0)."""
    a = math.radians(90.0 - sc.wall_angle)
    z0 = -sc.L0 * math.tan(math.radians(sc.wall_angle))

    def fields(x, y):
        v_rho, p, rho = _polar(kind, np.asarray(x, float), np.asarray(y, float) - z0, a)
        return amplitude * v_rho * x / rho, amplitude * v_rho * (y - z0) / rho, \
            amplitude * sc.eta0 * p

    return tuple(lambda x, y, i=i: fields(x, y)[i] for i in range(3))


def wall_distance(sc, x, y):
    """Distance of (x, y) from the nearer slanted wall (the line through the apex)."""
    a = math.radians(90.0 - sc.wall_angle)
    z = y + sc.L0 * math.tan(math.radians(sc.wall_angle))
    return z * math.sin(a) - np.abs(x) * math.cos(a)


def _cut_velocity(exact):
    """``grid -> (2, nfaces)``: the exact velocity on the inlet and outlet cuts, the outlet's
    scaled so that the midpoint fluxes balance; 0 on the walls (and the axis)."""
    fu, fw = exact[:2]

    def values(grid):
        mesh = grid.mesh
        x, y = (np.asarray(c) for c in mesh.faceCenters)
        inlet, outlet = (np.asarray(f, dtype=bool) for f in (grid.inlet, grid.outlet))
        v = np.where(inlet | outlet, [fu(x, y), fw(x, y)], 0.0)
        flux = np.asarray(mesh.scaledFaceAreas) * np.sum(np.asarray(mesh.faceNormals) * v, axis=0)
        v[:, outlet] *= -flux[inlet].sum() / flux[outlet].sum()
        return v

    return values


def creeping_model(n: int, kind: str, *, geometry: str | None = None, alpha: float = ALPHA,
                   **model_extras):
    """The Model of ``kind``'s truncated flow solved in ``geometry`` (default: its own), and
    the exact ``(vx, vy, p)``."""
    sc = creeping_scene(n, geometry or GEOMETRY[kind], alpha=alpha)
    exact = exact_flow(kind, sc)
    model = Model(sc, wall_velocity=_cut_velocity(exact),
                  open_faces=lambda grid: np.zeros(grid.mesh.numberOfFaces, bool),
                  **model_extras)
    return model, exact


def _misfit(u, w, eu, ew, keep, fit: bool = False) -> float:
    """Relative L2 error ||v - c e|| / ||c e|| of v = (u, w) against e = (eu, ew) over the
    cells ``keep``; c = 1, or (``fit``) the least-squares amplitude."""
    u, w, eu, ew = u[keep], w[keep], eu[keep], ew[keep]
    c = np.sum(u * eu + w * ew) / np.sum(eu ** 2 + ew ** 2) if fit else 1.0
    return float(np.sqrt(np.sum((u - c * eu) ** 2 + (w - c * ew) ** 2)
                         / np.sum((c * eu) ** 2 + (c * ew) ** 2)))


def creeping_errors(n: int, kind: str, **options) -> dict:
    """Solve ``kind``'s truncated flow and measure it (``options``: :func:`creeping_model`'s):
    the relative L2 velocity errors over all cells and over the cells at least AWAY from
    the walls, the mean-free pressure's, the misfit of the other flow's formula (its
    amplitude fitted) over both, the largest exact speed on the wall faces (what no slip
    on the stair steps drops) and the outlet's flux scaling minus 1, both relative."""
    t0 = time.perf_counter()
    model, exact = creeping_model(n, kind, **options)
    state, info = solve_steady(model)
    wall_time = time.perf_counter() - t0
    sc, mesh = model.scene, model.grid.mesh
    x, y = (np.asarray(c) for c in mesh.cellCenters)
    fx, fy = (np.asarray(c) for c in mesh.faceCenters)
    away = wall_distance(sc, x, y) >= AWAY
    every = np.ones_like(away)
    u, w = state["vx"], state["vy"]
    eu, ew = exact[0](x, y), exact[1](x, y)
    other = exact_flow({"cone": "wedge", "wedge": "cone"}[kind], sc)
    ou, ow = other[0](x, y), other[1](x, y)
    walls, outlet = (np.asarray(f, dtype=bool) for f in (model.grid.walls, model.grid.outlet))
    speed = np.hypot(eu, ew).max()
    velocity, pressure = flow_errors(model, state, exact)
    return {"velocity": velocity, "velocity_away": _misfit(u, w, eu, ew, away),
            "pressure": pressure,
            "other": _misfit(u, w, ou, ow, every, fit=True),
            "other_away": _misfit(u, w, ou, ow, away, fit=True),
            "wall_slip": float(np.hypot(exact[0](fx[walls], fy[walls]),
                                        exact[1](fx[walls], fy[walls])).max() / speed),
            "outlet_scaling": float(np.mean(model.disc.wall_velocity[1][outlet]
                                            / exact[1](fx[outlet], fy[outlet])) - 1),
            "cells": int(x.size), "away_cells": int(away.sum()), "wall_time_s": wall_time,
            "reason": info.reason, "hoop_factor": (model.flow.hoop_factor()
                                                   if model.flow.radius is not None else None)}
