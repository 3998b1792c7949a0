"""Manufactured solution on the funnel mask: variable viscosity eta(x, y),
full stress divergence div(eta (grad v + grad v^T)), forcing derived with sympy.

All exterior faces carry the exact velocity (a closed domain, pressure fixed
by its zero mean).  Expected orders: 2 for velocity in Stokes flow (central
viscous fluxes; the half-cell wall gradient is first order only in one cell
layer), about 1.5-2 for the pressure in L2 (first order in the corner cells),
and 1 with inertia (upwind convection).  Without the transpose term
grad(eta) . grad(v)^T the discrete solution converges to the wrong answer.
"""

import numpy as np
import pytest
import sympy as sp

import fipymodel as fm
from conftest import observed_order

X, Y = sp.symbols("x y")
U = sp.sin(sp.pi * X) * sp.cos(sp.pi * Y)
W = -sp.cos(sp.pi * X) * sp.sin(sp.pi * Y)          # div(U, W) = 0
P = sp.cos(sp.pi * X) * Y
J_FIELD = 1 + sp.Rational(1, 2) * (1 + sp.sin(2 * X)) * (1 + Y ** 2)
ETA = J_FIELD                                       # user viscosity law eta(J) = J


def forcing(inertia: bool):
    vel, xs = (U, W), (X, Y)
    out = []
    for i in range(2):
        stress = sum(sp.diff(ETA * (sp.diff(vel[i], xs[j]) + sp.diff(vel[j], xs[i])), xs[j])
                     for j in range(2))
        conv = U * sp.diff(vel[i], X) + W * sp.diff(vel[i], Y) if inertia else 0
        out.append(sp.lambdify((X, Y), conv - stress + sp.diff(P, xs[i]), "numpy"))
    return out


EXACT = [sp.lambdify((X, Y), e, "numpy") for e in (U, W, P, J_FIELD)]


def identity_law(J):
    return J


def mms_errors(n, inertia=False, transpose=True):
    fx, fy = forcing(inertia)
    fu, fw, fp, fJ = EXACT
    sc = fm.scene("funnel-newtonian", n=n, viscosity=identity_law, g=0.0, inertia=inertia,
                  J_field=lambda x, y: fJ(x, y) + 0 * x)

    def body(grid):
        x, y = (np.asarray(c) for c in grid.mesh.cellCenters)
        return np.array([fx(x, y), fy(x, y)])

    def wall_velocity(grid):
        x, y = (np.asarray(c) for c in grid.mesh.faceCenters)
        return np.array([fu(x, y), fw(x, y)])

    model = fm.Model(sc, body_force=body, wall_velocity=wall_velocity,
                     open_faces=lambda grid: np.zeros(grid.mesh.numberOfFaces, bool),
                     transpose_term=transpose)
    assert model.variable_viscosity and model.disc.closed
    state, info = fm.solve_steady(model)
    assert info["reason"] == "converged"
    x, y = (np.asarray(c) for c in model.grid.mesh.cellCenters)
    ue, we, pe = fu(x, y), fw(x, y), fp(x, y)
    ev = np.sqrt(np.sum((state.u - ue) ** 2 + (state.w - we) ** 2) / np.sum(ue ** 2 + we ** 2))
    dp = (state.p - state.p.mean()) - (pe - pe.mean())
    ep = np.sqrt(np.sum(dp ** 2) / np.sum((pe - pe.mean()) ** 2))
    return ev, ep


NS = [10, 20, 40]


@pytest.fixture(scope="module")
def stokes():
    return [mms_errors(n) for n in NS]


def test_velocity_second_order(stokes):
    ev = [e[0] for e in stokes]
    assert observed_order(NS, ev) >= 1.8
    assert ev[-1] < 1e-3


def test_pressure_order(stokes):
    assert observed_order(NS, [e[1] for e in stokes]) >= 1.5


def test_without_transpose_term_the_answer_is_wrong(stokes):
    without = [mms_errors(n, transpose=False) for n in NS]
    ev = [e[0] for e in without]
    assert observed_order(NS[1:], ev[1:]) < 0.5       # velocity stalls
    assert ev[-1] > 5 * stokes[-1][0]
    assert min(e[1] for e in without) > 1.0           # pressure wrong by over 100 %
    assert stokes[-1][1] < 0.1


def test_inertia_with_upwind_is_first_order():
    ev = [mms_errors(n, inertia=True)[0] for n in (20, 40, 80)]
    assert observed_order([20, 40, 80], ev) >= 0.9
