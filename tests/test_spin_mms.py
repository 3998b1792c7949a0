"""Manufactured solution of the micropolar medium on the funnel mask
(fipymodel.verification.manufactured_micropolar): eta(J) = J varies, Stokes,
s = 0, kappa = 1, gamma = 0.1, omega not curl(v)/2, exact velocity and omega
on every face of the closed box.

Measured (relative L2 errors at the cell centres, coupled Newton):

    n    velocity   omega      pressure
    10   1.133e-2   4.623e-3   8.86e-1
    20   2.860e-3   1.197e-3   2.89e-1
    40   7.192e-4   3.041e-4   8.81e-2
    80   1.802e-4   7.675e-5   2.59e-2

velocity and omega second order (orders 1.99 and 1.96 over n = 10 ... 40),
pressure 1.66 (first order in the corner cells, as without the spin).
These hold once the closed box's faces at y = 0 and y = H are walls for omega
too (test_a_closed_box_has_no_zero_gradient_faces_for_omega): with the outlet's
zero normal gradient kept there, omega's error grew, 2.4e-2, 3.2e-2, 5.4e-2,
9.9e-2 at n = 10 ... 80.
"""

import numpy as np
import pytest

import fipymodel as fm
from conftest import observed_order
from fipymodel.verification.manufactured_micropolar import micropolar_errors

NS = [10, 20, 40]


def converged(errors: dict) -> dict:
    """``errors`` after checking that it is a converged solve of the full problem."""
    assert errors["reason"] == "converged"
    assert errors["spin"] and errors["variable_viscosity"] and errors["closed"]
    # the default tolerances are 1e-8; the Newton solves end at 1e-13 and below
    assert max(errors["residuals"].values()) < 1e-8
    return errors


@pytest.fixture(scope="module")
def exact_problem():
    return [converged(micropolar_errors(n)) for n in NS]


def test_velocity_and_omega_second_order(exact_problem):
    ev = [e["velocity"] for e in exact_problem]
    eo = [e["omega"] for e in exact_problem]
    assert observed_order(NS, ev) >= 1.8
    assert observed_order(NS, eo) >= 1.8
    # measured at n = 40: 7.19e-4 and 3.04e-4; bounds 25 % above them
    assert ev[-1] < 9e-4
    assert eo[-1] < 3.8e-4


def test_pressure_order(exact_problem):
    # measured 1.66 over n = 10 ... 40 (the flow-only problem's bound, tests/test_mms.py)
    assert observed_order(NS, [e["pressure"] for e in exact_problem]) >= 1.5


def test_without_the_couple_the_answer_is_wrong(exact_problem):
    """Dropping m leaves omega wrong by about 14 % at every n, and the velocity stalls."""
    without = [converged(micropolar_errors(n, couple=False)) for n in NS[1:]]
    assert min(e["omega"] for e in without) > 0.1                  # measured 0.137
    assert without[-1]["omega"] > 100 * exact_problem[-1]["omega"]
    assert without[-1]["velocity"] > 3 * exact_problem[-1]["velocity"]   # measured 4.8x
    assert observed_order(NS[1:], [e["velocity"] for e in without]) < 1.0  # measured 0.49


@pytest.mark.parametrize("signs, field, bound", [
    ((-1.0, 1.0), "pressure", 1.0),     # kappa rot omega with the wrong sign: measured 5.9, 6.1
    ((1.0, -1.0), "omega", 0.5),        # kappa curl v with the wrong sign: measured 1.07, 1.07
])
def test_a_wrong_coupling_sign_is_caught(exact_problem, signs, field, bound):
    """f or m derived with the opposite sign of a coupling term (the
    discretisation's sign error seen from the other side) gives O(1) errors."""
    wrong = [converged(micropolar_errors(n, signs=signs)) for n in NS[1:]]
    assert min(e[field] for e in wrong) > bound
    assert wrong[-1]["velocity"] > 10 * exact_problem[-1]["velocity"]   # measured 15x, 34x


def test_a_closed_box_has_no_zero_gradient_faces_for_omega():
    """The faces at y = 0 and y = H of a closed box are walls: omega takes its
    wall value there, not the outlet's (or inlet's) zero normal gradient."""
    model = fm.Model(fm.scene("cavity", n=8, kappa=1.0, gamma=0.1))
    assert model.disc.closed
    assert not model.balance("spin").coupling.zero_gradient.any()


@pytest.mark.slow
def test_second_order_up_to_n80():
    ns = [20, 40, 80]
    errors = [converged(micropolar_errors(n)) for n in ns]
    assert observed_order(ns, [e["velocity"] for e in errors]) >= 1.9    # measured 1.99
    assert observed_order(ns, [e["omega"] for e in errors]) >= 1.9       # measured 1.98
    # measured at n = 80: 1.80e-4 and 7.68e-5; bounds 25 % above them
    assert errors[-1]["velocity"] < 2.25e-4 and errors[-1]["omega"] < 9.6e-5
    assert np.all(np.diff([e["pressure"] for e in errors]) < 0)
