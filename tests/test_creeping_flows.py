"""Exact creeping flows towards the apex of a cone and of a plane wedge
(fipymodel.verification.creeping_flows): about the apex (rho, theta), theta from the axis,

    cone:   v_rho = A (cos^2 theta - cos^2 alpha) / rho^2,  p = 2 A eta (3 cos^2 theta - 1)
                                                                  / (3 rho^3)
    wedge:  v_rho = A (cos 2 theta - cos 2 alpha) / rho,     p = 2 A eta cos(2 theta) / rho^2

Both formulas (and their flow rates) are right: sympy finds each one a Stokes solution in
its own geometry only, the cone's only with the hoop stress.  Numerically: alpha = 30
degrees, L = H = 1 (apex 0.733 below the outlet, outlet radius 0.423), A = -1, eta = 1;
the cone solved on the axisymmetric section, the wedge on the plane one, each with its
exact velocity on the inlet and outlet cuts, no slip on the stair-step walls, closed
(relative L2 at the cell centres; "away": the cells at least 0.1 from the walls, about
84 %; "other": the misfit of the other flow's formula, its amplitude fitted):

    cone  n  velocity  away      pressure  other   wall slip  outlet scaling
          10 6.14e-2   5.40e-2   2.00e-1   0.264   0.115      +6.7e-2
          20 1.83e-2   1.65e-2   8.00e-2   0.248   0.037      +5.2e-3
          40 5.11e-3   4.08e-3   5.09e-2   0.246   0.021      -1.2e-3
          80 2.87e-3   2.37e-3   3.30e-2   0.247   0.012      -2.6e-4
    wedge 10 3.31e-2   2.39e-2   2.58e-1   0.241   0.136      +2.7e-2
          20 1.21e-2   8.81e-3   1.28e-1   0.247   0.051      +2.9e-3
          40 4.15e-3   2.63e-3   9.05e-2   0.248   0.028      -2.1e-4
          80 2.18e-3   1.42e-3   6.04e-2   0.248   0.015      -4.0e-5

Velocity orders by doubling: cone 1.74, 1.84, 0.83 (away 1.71, 2.01, 0.78), wedge 1.45,
1.54, 0.93 (away 1.44, 1.74, 0.89); least squares over n = 10 ... 40: cone 1.79, wedge
1.50, over 10 ... 80: 1.51, 1.33.  The stair steps limit it: no slip is imposed on faces
up to a cell off the cone, where the exact speed is O(h) ("wall slip": its largest value
on the wall faces over the largest speed, order about 1), so the order falls towards 1
as the coarse grids' faster start runs out; the error away from the walls is as large
(the wall's error reaches the interior: Stokes flow is elliptic).  The pressure, first
order at best next to the stair-step corners: 1.32, 0.65, 0.63 (cone), 1.02, 0.49, 0.58
(wedge).  The midpoint fluxes of the two cuts differ by the outlet scaling (~h^2; the
outlet's prescribed velocity carries it, so that the closed box's continuity holds).

The geometry decides the flow: the axisymmetric answer is 25 % off any wedge flow and
the plane answer 25 % off any cone flow at every n (48 x and 60 x their own errors at
n = 40).  The cone
without the hoop term (FlowBalance.hoop -> None) stalls: velocity 5.87e-2, 1.45e-2,
1.18e-2, 1.22e-2 (2.3 x the correct error at n = 40, 4.2 x at 80), pressure 0.29, 0.29,
0.30, 0.31.  Constant eta: no transpose term, hoop factor 1; forcing the transpose term
(hoop factor 2) gives 5.92e-3 at n = 40 (the discrete transpose term of a constant eta
is not exactly zero next to the stair steps).  Solved on the plane section instead, the
cone's cut data give a wedge-like flow (43 % off the cone, 1.6 % off the fitted wedge).
"""

import pytest
import sympy as sp

from conftest import observed_order
from fipymodel.balances.flow import FlowBalance
from fipymodel.verification.creeping_flows import creeping_errors, stokes_residuals

NS = [10, 20, 40]
#: measured at n = 40: relative L2 errors of velocity and pressure
MEASURED = {"cone": (5.11e-3, 5.09e-2), "wedge": (4.15e-3, 9.05e-2)}


def test_each_formula_solves_stokes_in_its_own_geometry_only():
    assert stokes_residuals("cone") == [0, 0, 0]
    assert stokes_residuals("wedge") == [0, 0, 0]
    assert stokes_residuals("cone", "plane")[0] != 0
    assert stokes_residuals("wedge", "axisymmetric")[0] != 0
    r_momentum, z_momentum, continuity = stokes_residuals("cone", hoop=False)
    assert r_momentum != 0 and z_momentum == 0 and continuity == 0


def test_the_flow_rates_of_the_formulas():
    """(2 pi / 3) A (1 - cos a)^2 (1 + 2 cos a) through a cap of the cone,
    A (sin 2a - 2a cos 2a) through an arc of the wedge."""
    t, a, A = sp.symbols("theta alpha A", positive=True)
    cone = 2 * sp.pi * sp.integrate(A * (sp.cos(t) ** 2 - sp.cos(a) ** 2) * sp.sin(t), (t, 0, a))
    wedge = sp.integrate(A * (sp.cos(2 * t) - sp.cos(2 * a)), (t, -a, a))
    assert sp.simplify(cone - 2 * sp.pi / 3 * A * (1 - sp.cos(a)) ** 2 * (1 + 2 * sp.cos(a))) == 0
    assert sp.simplify(wedge - A * (sp.sin(2 * a) - 2 * a * sp.cos(2 * a))) == 0


@pytest.fixture(scope="module", params=["cone", "wedge"])
def solved(request):
    out = [creeping_errors(n, request.param) for n in NS]
    assert all(e["reason"] == "converged" for e in out)
    return request.param, out


def test_the_truncated_flows_converge_at_about_first_order(solved):
    kind, errors = solved
    velocity, pressure = MEASURED[kind]
    for key in ("velocity", "velocity_away"):
        e = [x[key] for x in errors]
        assert observed_order(NS, e) >= 1.0 and e[-1] < 1.1 * velocity      # measured >= 1.5
    p = [x["pressure"] for x in errors]
    assert observed_order(NS, p) >= 0.6 and p[-1] < 1.1 * pressure          # 0.99, 0.76


def test_the_stair_steps_drop_a_first_order_slip(solved):
    _, errors = solved
    slip = [e["wall_slip"] for e in errors]
    assert 0.8 <= observed_order(NS, slip) <= 1.5 and slip[-1] < 0.03        # 1.23, 1.15
    assert abs(errors[-1]["outlet_scaling"]) < 2e-3                          # -1.2e-3, -2.1e-4


def test_the_other_geometrys_formula_is_a_different_flow(solved):
    _, errors = solved
    assert all(0.2 < e["other"] < 0.3 and 0.2 < e["other_away"] < 0.3 for e in errors)
    assert errors[-1]["other"] > 40 * errors[-1]["velocity"]                 # 48 x, 60 x


def test_the_cone_without_the_hoop_term_stalls(monkeypatch):
    correct = creeping_errors(NS[-1], "cone")
    assert correct["hoop_factor"] == 1.0                 # constant eta: no transpose term
    monkeypatch.setattr(FlowBalance, "hoop", lambda self, state: None)
    wrong = [creeping_errors(n, "cone")["velocity"] for n in NS[1:]]
    assert observed_order(NS[1:], wrong) < 0.5                               # 0.30
    assert wrong[-1] > 2 * correct["velocity"]                               # 2.3 x
    assert creeping_errors(NS[-1], "cone")["pressure"] > 4 * correct["pressure"]   # 5.9 x


def test_the_transpose_term_with_hoop_factor_two_agrees():
    forced = creeping_errors(NS[-1], "cone", transpose_term=True)
    assert forced["hoop_factor"] == 2.0
    assert forced["velocity"] < 1.25 * MEASURED["cone"][0]                   # 5.92e-3
