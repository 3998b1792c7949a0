"""Manufactured solution of a declared field coupled two-way with the flow on the funnel
mask (fipymodel.verification.manufactured_declared): eta = J (1 + A c), c convected
(van Leer deferred correction) and diffusing with Gamma = D (1 + c^2), its source relaxing
towards the manufactured c, every expression given to the scene as text.

Measured (coupled Newton; relative L2 errors at the cell centres):

    n    velocity   pressure   c
    10   1.133e-2   1.27       2.309e-3
    20   2.895e-3   4.18e-1    6.965e-4
    40   7.330e-4   1.29e-1    1.999e-4
    80   1.842e-4   3.81e-2    5.46e-5

orders velocity 1.97, 1.98, 1.99; c 1.73, 1.80, 1.87 (the limiter clips at the extrema of
c, rising towards 2); pressure 1.60, 1.70, 1.76.  SIMPLEC gives the same errors to four
digits (n = 20, 40).  Wrong answers are caught: with upwind convection c is first order
(4.35e-3, 2.40e-3 at n = 20, 40); a viscosity that forgets c (eta = J, the force derived
with c) stalls the velocity at 8.07e-2, 8.03e-2 (110 x the coupled error at n = 40).
"""

import pytest

from conftest import observed_order
from fipymodel.verification.manufactured_declared import declared_errors

NS = [10, 20, 40]


@pytest.fixture(scope="module")
def errors():
    out = [declared_errors(n) for n in NS]
    for e in out:
        assert e["reason"] == "converged" and e["variable_viscosity"] and e["closed"]
    return out


def test_velocity_and_the_declared_field_converge_at_second_order(errors):
    velocity = [e["velocity"] for e in errors]
    c = [e["c"] for e in errors]
    assert observed_order(NS, velocity) >= 1.9 and velocity[-1] < 8e-4
    assert observed_order(NS, c) >= 1.7 and c[-1] < 2.2e-4
    assert observed_order(NS, [e["pressure"] for e in errors]) >= 1.5


def test_a_viscosity_that_forgets_the_field_is_caught(errors):
    one_way = declared_errors(NS[-1], coupled=False)
    assert one_way["velocity"] > 50 * errors[-1]["velocity"]
