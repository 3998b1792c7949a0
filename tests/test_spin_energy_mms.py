"""Manufactured solution of spin and energy together on the funnel mask
(fipymodel.verification.manufactured_coupled): Stokes, J prescribed,
eta(J, T) = J exp(-beta T) with beta = 0.5, kappa = 1, gamma = 0.1, s = 0,
Pe = 20, Ec = 0.1, T convected with the van Leer deferred correction, the heat
source carrying the full dissipation Phi = (2 eta + kappa) D:D
+ 2 kappa (curl(v)/2 - omega)^2 + gamma |grad omega|^2.  The Model decides its
own terms: no transpose_term is passed, so the transpose viscous term is there
only because assembly by need found eta variable.

Expected orders: 2 for velocity and omega (central viscous and spin-gradient
fluxes; the half-cell wall distance of the Dirichlet faces is first order in
one cell layer only) and 2 for T (central conduction, TVD convection, the
dissipation from Gauss gradients, second order in the interior), 1.5-2 for the
pressure in L2 (first order in the corner cells).  Measured (coupled Newton,
SuperLU; relative L2 errors at the cell centres; wall time of the solve on a
shared 2-core machine):

    n    velocity   omega      T          pressure   wall
    10   1.126e-2   4.608e-3   1.231e-2   6.75e-1    3.5 s
    20   2.842e-3   1.178e-3   2.949e-3   2.08e-1    3.0 s
    40   7.143e-4   2.967e-4   7.250e-4   6.19e-2    5 s
    80   1.790e-4   7.451e-5   1.801e-4   1.80e-2    16 s

least-squares orders over n = 10 ... 40: velocity 1.99, omega 1.98, T 2.04,
pressure 1.72 (over 20 ... 80: 1.99, 1.99, 2.02, 1.77).  The errors do not
move when the Newton tolerance goes from 1e-8 to 1e-12 (6 digits, n = 20;
the energy rows end near 1e-9 because the TVD correction is not in the
Jacobian).  The velocity and omega errors are within 3 % of the spin-only
problem's (tests/test_spin_mms.py: 7.19e-4, 3.04e-4 at n = 40), T 32 % above
the thermal-only problem's (5.48e-4), which has no micropolar heating.

Wrong answers are caught (measured):

* the model forced to drop the transpose term (``transpose_term=False``): the
  velocity error stalls, 5.34e-3, 4.11e-3, 3.94e-3 at n = 20, 40, 80 (order
  0.38, then 0.06), 5.8 x the correct error at n = 40 and 22 x at n = 80; the
  pressure is off by 172 % at every n, omega stalls at 3.5e-3 too;
* the heat source derived without the micropolar dissipation (Phi = 2 eta D:D,
  as an energy balance missing the spin terms would see): T off by 27 % at
  every n (0.259, 0.273, 0.277 at n = 10, 20, 40); without its smallest part
  alone, gamma |grad omega|^2: T 3.14e-2 and 3.35e-2 at n = 20, 40 (10.6 x
  and 46 x the correct error); without kappa D:D 5.9e-2, 6.2e-2; without
  2 kappa (curl(v)/2 - omega)^2 0.191, 0.194.
"""

import pytest

from conftest import observed_order
from fipymodel.verification.manufactured_coupled import DISSIPATION_PARTS, coupled_errors

NS = [10, 20, 40]
#: the heat source without the micropolar parts of Phi (only 2 eta D:D)
VISCOUS_ONLY = ("viscous",)


def converged(errors: dict, transpose: bool = True) -> dict:
    """``errors`` after checking that it is a converged solve of the full
    coupled problem, with the transpose term as the Model chose it."""
    assert errors["reason"] == "converged"
    assert errors["spin"] and errors["energy"] and errors["thermal_viscosity"]
    assert errors["variable_viscosity"] and errors["closed"]
    assert errors["transpose_term"] is transpose
    assert max(errors["residuals"].values()) < 1e-8
    return errors


@pytest.fixture(scope="module")
def coupled():
    return [converged(coupled_errors(n)) for n in NS]


def test_the_model_assembles_every_coupling_by_itself(coupled):
    """Nothing is forced: eta varies in J and T, so the Model assembles the
    transpose term; converged() checks it for every n of the fixture."""
    assert all(e["transpose_term"] for e in coupled)


def test_velocity_omega_and_temperature_second_order(coupled):
    ev, eo, eT = ([e[k] for e in coupled] for k in ("velocity", "omega", "T"))
    assert observed_order(NS, ev) >= 1.8                               # measured 1.99
    assert observed_order(NS, eo) >= 1.8                               # measured 1.98
    assert observed_order(NS, eT) >= 1.8                               # measured 2.04
    # n = 40 measured 7.14e-4, 2.97e-4, 7.25e-4: bounds 25 % above
    assert ev[-1] < 8.9e-4
    assert eo[-1] < 3.7e-4
    assert eT[-1] < 9.1e-4


def test_pressure_order(coupled):
    assert observed_order(NS, [e["pressure"] for e in coupled]) >= 1.5   # measured 1.72
    assert coupled[-1]["pressure"] < 7.7e-2                            # measured 6.19e-2


def test_without_the_transpose_term_the_velocity_is_wrong(coupled):
    """The Model forced to leave div(eta (grad v)^T) out: at n = 40 the velocity
    error is 5.8 x the correct one and above the correct n = 20 error (it has
    stopped converging), the pressure is off by over 100 %."""
    without = converged(coupled_errors(40, transpose_term=False), transpose=False)
    assert without["velocity"] > 4 * 8.9e-4                           # measured 4.11e-3
    assert without["velocity"] > coupled[1]["velocity"]               # measured 2.84e-3 at n = 20
    assert without["pressure"] > 1.0                                   # measured 1.72
    assert without["omega"] > 5 * coupled[-1]["omega"]                 # measured 3.49e-3, 11.8 x


def test_without_the_micropolar_dissipation_t_is_wrong(coupled):
    """q derived from Phi = 2 eta D:D alone (as an energy balance that forgot the
    micropolar parts would compute) leaves T wrong by 27 % at n = 20, 92 x the
    correct error; the slow test drops each micropolar part alone."""
    wrong = converged(coupled_errors(20, parts=VISCOUS_ONLY))
    assert wrong["T"] > 0.2                                            # measured 0.273
    assert wrong["T"] > 50 * coupled[1]["T"]                           # measured 92 x
    assert wrong["velocity"] > 2 * coupled[1]["velocity"]             # through eta(T): 4.1 x


@pytest.mark.slow
def test_orders_to_n80_and_the_wrong_answers_stall():
    ns = [20, 40, 80]
    errors = [converged(coupled_errors(n)) for n in ns]
    for key in ("velocity", "omega", "T"):                             # measured 1.99, 1.99, 2.02
        assert observed_order(ns, [e[key] for e in errors]) >= 1.9, key
    # n = 80 measured 1.79e-4, 7.45e-5, 1.80e-4: bounds 25 % above
    assert errors[-1]["velocity"] < 2.24e-4
    assert errors[-1]["omega"] < 9.3e-5
    assert errors[-1]["T"] < 2.25e-4
    without = [converged(coupled_errors(n, transpose_term=False), transpose=False)
               for n in ns]
    ev = [e["velocity"] for e in without]
    assert observed_order(ns, ev) < 0.5                                 # measured 0.22
    assert ev[-1] > 10 * errors[-1]["velocity"]                         # measured 22 x
    # each micropolar part of Phi left out of q alone, at n = 20 and 40: T stalls
    # (measured 5.9e-2, 6.2e-2 without kappa D:D; 0.191, 0.194 without
    # 2 kappa (curl(v)/2 - omega)^2; 3.14e-2, 3.35e-2 without gamma |grad omega|^2)
    for dropped in DISSIPATION_PARTS[1:]:
        parts = tuple(p for p in DISSIPATION_PARTS if p != dropped)
        eT = [converged(coupled_errors(n, parts=parts))["T"] for n in ns[:2]]
        assert eT[1] > 0.9 * eT[0], dropped                             # measured: grows
        assert eT[1] > 30 * errors[1]["T"], dropped                     # measured 46 x and more
