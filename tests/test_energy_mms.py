"""Manufactured solution of the energy balance on the funnel mask
(fipymodel.verification.manufactured_thermal): Stokes, J prescribed,
eta(J, T) = J exp(-beta T) with beta = 0.5, Pe = 20, Ec = 0.1, T convected by
the Rhie-Chow fluxes with the van Leer deferred correction (thermal_scheme = "tvd").

Expected orders: 2 for velocity (central viscous fluxes) and for T (TVD:
second order where T is smooth; the limiter clips at the extrema of T along
the closed streamlines, a strip of O(h) cells, which did not show in the L2
order), 1.5-2 for the pressure in L2 (first order in the corner cells), and 1
for T with upwind convection.  Measured (coupled Newton, SuperLU):

    n    velocity   T          pressure   wall
    10   1.117e-2   9.244e-3   5.970e-1   0.7 s
    20   2.882e-3   2.213e-3   1.924e-1   0.5 s
    40   7.333e-4   5.478e-4   5.857e-2   1.1 s
    80   1.847e-4   1.369e-4   1.725e-2   5.1 s

orders 10 -> 80: velocity 1.96, 1.97, 1.99; T 2.06, 2.01, 2.00; pressure 1.63, 1.72, 1.76.
"""

import pytest

from conftest import observed_order
from fipymodel.verification.manufactured_thermal import thermal_errors

NS = [10, 20, 40]


def _converged(errors):
    for e in errors:
        assert e["reason"] == "converged"
        assert e["closed"] and e["energy"] and e["variable_viscosity"] and e["thermal_viscosity"]
    return errors


@pytest.fixture(scope="module")
def tvd():
    return _converged([thermal_errors(n) for n in NS])


def test_velocity_and_temperature_second_order(tvd):
    assert observed_order(NS, [e["velocity"] for e in tvd]) >= 1.8      # measured 1.96
    assert observed_order(NS, [e["T"] for e in tvd]) >= 1.8             # measured 2.04
    # n = 40 measured 7.33e-4 and 5.48e-4: bounds 10 % above
    assert tvd[-1]["velocity"] < 8.1e-4
    assert tvd[-1]["T"] < 6.0e-4


def test_pressure_order(tvd):
    assert observed_order(NS, [e["pressure"] for e in tvd]) >= 1.5      # measured 1.68
    assert tvd[-1]["pressure"] < 6.5e-2                                 # measured 5.86e-2


def test_upwind_temperature_is_first_order(tvd):
    upwind = _converged([thermal_errors(n, scheme="upwind") for n in NS])
    eT = [e["T"] for e in upwind]
    assert observed_order(NS, eT) < 1.2                                 # measured 0.87
    assert eT[-1] > 10 * tvd[-1]["T"]                                   # measured 25 x
    # through eta(J, T) the flow inherits T's first-order error (velocity 1.53 over 20 -> 40)
    assert upwind[-1]["velocity"] > 1.3 * tvd[-1]["velocity"]           # measured 1.5 x


def test_without_heat_source_the_answer_is_wrong(tvd):
    ns = NS[:2]
    without = _converged([thermal_errors(n, heat=False) for n in ns])
    eT = [e["T"] for e in without]
    assert observed_order(ns, eT) < 0.3                                 # measured -0.09: stalls
    assert min(eT) > 0.2                                                # measured 0.22, 0.24
    assert without[-1]["velocity"] > 10 * tvd[-1]["velocity"]          # n = 20: 3.0e-2, 41 x


def test_the_flow_feels_exp_minus_beta_t(tvd):
    # f and q derived for beta = 0, the model with beta = 0.5: the flow's
    # viscosity must carry exp(-beta T) for the check to pass
    wrong = _converged([thermal_errors(20, source_beta=0.0)])[0]
    assert wrong["velocity"] > 10 * tvd[1]["velocity"]                 # measured 24 x
    assert wrong["T"] > 0.2                                             # measured 0.25


@pytest.mark.slow
def test_orders_to_n80():
    ns = [20, 40, 80]
    errors = _converged([thermal_errors(n) for n in ns])
    assert observed_order(ns, [e["velocity"] for e in errors]) >= 1.9  # measured 1.98
    assert observed_order(ns, [e["T"] for e in errors]) >= 1.9         # measured 2.01
    # n = 80 measured 1.85e-4 and 1.37e-4: bounds 10 % above
    assert errors[-1]["velocity"] < 2.0e-4
    assert errors[-1]["T"] < 1.5e-4
    upwind = [thermal_errors(n, scheme="upwind")["T"] for n in ns]
    assert observed_order(ns, upwind) < 1.1                            # measured 0.89


@pytest.mark.slow
def test_simplec_reaches_the_coupled_answer(tvd):
    simplec = _converged([thermal_errors(20, solver="simplec")])[0]
    for key in ("velocity", "T", "pressure"):                          # measured equal to 4 digits
        assert simplec[key] == pytest.approx(tvd[1][key], rel=1e-2)
