"""Manufactured solution on the funnel mask (fipymodel.verification.manufactured): variable
viscosity eta(x, y) and the full stress div(eta (grad v + grad v^T)).

Expected orders: 2 for velocity in Stokes flow (central viscous fluxes; the
half-cell wall gradient is first order only in one cell layer), about 1.5-2
for the pressure in L2 (first order in the corner cells), and 1 with inertia
(upwind convection).  Without the transpose term grad(eta) . grad(v)^T the
discrete solution converges to the wrong answer.
"""

import pytest

from conftest import observed_order
from fipymodel.verification.manufactured import manufactured_errors

NS = [10, 20, 40]


@pytest.fixture(scope="module")
def stokes():
    out = [manufactured_errors(n) for n in NS]
    for e in out:
        assert e["reason"] == "converged" and e["variable_viscosity"] and e["closed"]
    return out


def test_velocity_second_order(stokes):
    ev = [e["velocity"] for e in stokes]
    assert observed_order(NS, ev) >= 1.8
    assert ev[-1] < 1e-3


def test_pressure_order(stokes):
    assert observed_order(NS, [e["pressure"] for e in stokes]) >= 1.5


def test_without_transpose_term_the_answer_is_wrong(stokes):
    without = [manufactured_errors(n, transpose=False) for n in NS]
    ev = [e["velocity"] for e in without]
    assert observed_order(NS[1:], ev[1:]) < 0.5       # velocity stalls
    assert ev[-1] > 5 * stokes[-1]["velocity"]
    assert min(e["pressure"] for e in without) > 1.0  # pressure wrong by over 100 %
    assert stokes[-1]["pressure"] < 0.1


def test_inertia_with_upwind_is_first_order():
    ns = [20, 40, 80]
    ev = [manufactured_errors(n, inertia=True)["velocity"] for n in ns]
    assert observed_order(ns, ev) >= 0.9
