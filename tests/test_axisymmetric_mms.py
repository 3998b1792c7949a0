"""Manufactured solutions on an axisymmetric section of the funnel
(fipymodel.verification.manufactured_axisymmetric): Stokes, eta(J) = J, the body force
from the cylindrical stress divergence (1/r) d/dr(r tau_rr) + d tau_rz/dz - tau_thth / r,
tau_thth = 2 eta v_r / r.  The Model decides its terms: eta varies, so the transpose
term is in and the hoop factor is c = 2.

Closed box, J prescribed (psi = (1 - cos(pi r)) sin(pi z) / pi^2, p = cos(pi r) z,
J = 1 + (1 + cos(pi r))(1 + z^2) / 2; relative L2 errors at the cell centres, coupled
Newton, one iteration (J given: the problem is linear):

    n    velocity   pressure   | inertia: velocity  pressure
    10   1.331e-2   9.55e-1    |          1.297e-2  1.14
    20   3.428e-3   2.64e-1    |          3.298e-3  3.57e-1
    40   8.645e-4   7.30e-2    |          8.118e-4  1.19e-1
    80   2.165e-4   2.09e-2    |          1.947e-4  4.37e-2

orders velocity 1.96, 1.99, 2.00, pressure 1.85, 1.85, 1.81 (least squares over
10 ... 40: 1.97, 1.85); with upwind inertia (Re ~ 1) velocity still 1.98, 2.02, 2.06 on
these grids, pressure 1.67, 1.58, 1.44.  The error is spread evenly over the columns,
the axis column included (n = 40: 6.5e-4 rms there, 5.8e-4 beyond r = 5h).  SIMPLEC
gives the coupled errors to 4 digits (3.428e-3 at n = 20).

J solved by its own balance (the funnel's open inlet J = J0 = 2 and outlet, a core flow
r < r0 = L0 = 0.4 with the through-flow -(1 - r^2/r0^2)^5, chi = v . grad J_m
+ (J_m - J) at the cell centres, eta = J the solved J):

    n    velocity   pressure   J (TVD)    J (upwind)
    10   1.304e-1   2.53       1.136e-2   1.225e-2
    20   3.133e-2   6.40e-1    2.684e-3   5.163e-3
    40   7.628e-3   1.48e-1    6.366e-4   2.565e-3
    80   1.830e-3   3.92e-2    1.432e-4

orders velocity 2.06, 2.04, 2.06, pressure 1.98, 2.11, 1.92, J 2.08, 2.08, 2.15 (TVD),
1.25, 1.01 (upwind: first order, as it should).  The core's curvature (s^5) makes the
constants large; the error is largest in the axis column and second order there too.
Newton with upwind J: 5 iterations; TVD 16-17 (its correction is not in the Jacobian).

Wrong answers are caught (measured, closed box unless said):

* no hoop term (FlowBalance.hoop -> None): velocity 9.38e-2, 7.15e-2, 6.54e-2, 6.40e-2
  at n = 10 ... 80 (orders 0.39, 0.13, 0.03: stalls; 76 x the correct error at n = 40),
  pressure 18.8 ... 21.5; with J solved: pressure 3.95 against 0.148 (27 x) at n = 40,
  velocity 1.97e-2 (2.6 x);
* the hoop factor 1 with the transpose term (c = 1 where the full stress needs 2):
  velocity 3.12e-2 at n = 40 (36 x), 3.06e-2 at n = 80; pressure 9.6;
* the transpose term forced out (transpose_term=False, c = 1 consistently, eta varies):
  velocity 1.134e-3, 1.195e-3 at n = 40, 80 (stalls; 5.5 x at n = 80), pressure 2.62
  at n = 40 (36 x).
"""

import numpy as np
import pytest
import sympy as sp

from conftest import observed_order
from fipymodel.balances.flow import FlowBalance
from fipymodel.verification.manufactured_axisymmetric import (axisymmetric_errors,
                                                              axisymmetric_fields,
                                                              transported_errors)

NS = [10, 20, 40]


def converged(errors: dict) -> dict:
    assert errors["reason"] == "converged" and errors["variable_viscosity"]
    assert max(errors["residuals"].values()) < 1e-8
    return errors


@pytest.fixture(scope="module")
def closed():
    out = [converged(axisymmetric_errors(n)) for n in NS]
    assert all(e["closed"] and e["transpose_term"] and e["hoop_factor"] == 2.0 for e in out)
    return out


@pytest.fixture(scope="module")
def transported():
    out = [converged(transported_errors(n)) for n in NS]
    assert all(e["microinertia"] and not e["closed"] for e in out)
    return out


def test_the_manufactured_fields_are_divergence_free_and_regular_on_the_axis():
    """(1/r) d(r v_r)/dr + dv_z/dz = 0; v_r odd in r, v_z, p, J even (smooth through the
    axis); the numeric velocity finite on the axis faces (v_r = 0 there)."""
    (r, z), fields = axisymmetric_fields()
    U, W, P, J = (f.replace(sp.sinc, lambda a: sp.sin(a) / a) for f in fields)
    assert sp.simplify(sp.diff(r * U, r) / r + sp.diff(W, z)) == 0
    assert sp.simplify(U + U.subs(r, -r)) == 0
    assert all(sp.simplify(f - f.subs(r, -r)) == 0 for f in (W, P, J))
    fu, fw = (sp.lambdify((r, z), f, "numpy") for f in fields[:2])
    assert fu(0.0, 0.3) == 0.0 and np.isfinite(fw(0.0, 0.3))


def test_closed_box_velocity_second_order_pressure_near_it(closed):
    velocity, pressure = ([e[k] for e in closed] for k in ("velocity", "pressure"))
    assert observed_order(NS, velocity) >= 1.9 and velocity[-1] < 9.5e-4   # 1.97, 8.65e-4
    assert observed_order(NS, pressure) >= 1.7 and pressure[-1] < 8e-2     # 1.85, 7.30e-2


def test_closed_box_with_inertia_and_simplec():
    inertia = [converged(axisymmetric_errors(n, inertia=True))["velocity"] for n in NS[1:]]
    assert observed_order(NS[1:], inertia) >= 1.5 and inertia[-1] < 9e-4    # 2.02, 8.12e-4
    simplec = axisymmetric_errors(20, solver="simplec")
    assert simplec["reason"] == "converged"
    assert simplec["velocity"] == pytest.approx(3.4281e-3, rel=1e-3)


def test_a_model_without_the_hoop_term_stalls(closed, monkeypatch):
    monkeypatch.setattr(FlowBalance, "hoop", lambda self, state: None)
    wrong = [axisymmetric_errors(n)["velocity"] for n in NS[1:]]
    assert observed_order(NS[1:], wrong) < 0.5                              # 0.13
    assert wrong[-1] > 30 * closed[-1]["velocity"]                          # 76 x


def test_a_hoop_factor_of_one_with_the_transpose_term_is_caught(closed, monkeypatch):
    monkeypatch.setattr(FlowBalance, "hoop_factor", lambda self: 1.0)
    wrong = axisymmetric_errors(NS[-1])
    assert wrong["velocity"] > 15 * closed[-1]["velocity"]                  # 36 x
    assert wrong["pressure"] > 50 * closed[-1]["pressure"]                  # 132 x


def test_dropping_the_transpose_term_shows_in_the_pressure(closed):
    wrong = axisymmetric_errors(NS[-1], transpose_term=False)
    assert wrong["hoop_factor"] == 1.0
    assert wrong["pressure"] > 10 * closed[-1]["pressure"]                  # 36 x


def test_solved_J_velocity_and_J_second_order(transported):
    velocity, pressure, J = ([e[k] for e in transported] for k in ("velocity", "pressure", "J"))
    assert observed_order(NS, velocity) >= 1.9 and velocity[-1] < 8.4e-3   # 2.05, 7.63e-3
    assert observed_order(NS, J) >= 1.9 and J[-1] < 7e-4                   # 2.08, 6.37e-4
    assert observed_order(NS, pressure) >= 1.8 and pressure[-1] < 0.165    # 2.05, 0.148


def test_solved_J_upwind_is_first_order(transported):
    upwind = [converged(transported_errors(n, scheme="upwind"))["J"] for n in NS[1:]]
    assert 0.8 <= observed_order(NS[1:], upwind) <= 1.3                     # 1.01
    assert upwind[-1] > 3 * transported[-1]["J"]                            # 4.0 x


def test_solved_J_without_the_hoop_term_is_caught(transported, monkeypatch):
    monkeypatch.setattr(FlowBalance, "hoop", lambda self, state: None)
    wrong = transported_errors(NS[-1])
    assert wrong["pressure"] > 10 * transported[-1]["pressure"]             # 27 x
    assert wrong["velocity"] > 2 * transported[-1]["velocity"]              # 2.6 x
