"""Manufactured solution of the compressible medium on the open funnel
(fipymodel.verification.manufactured_compressible): div(rho v) = 0, Stokes with the bulk
term grad(lambda div v) and the weight rho g, div(rho J v) = rho chi with J solved (TVD),
rho = exp(p/K) (1 + delta (J0 - J)/(J0 - 1)), K = 3, delta = 0.3, J0 = 2 (rho from 1.19
to 1.47), eta = J; rho v = curl psi in the core |x| < L0 = 0.4; p = p0 on the inlet and
0 on the outlet (the exact values: the pressure level is the exact one, measured as it
is, not mean-free).

Measured (coupled Newton; relative L2 errors at the cell centres):

    zeta = 0     n   velocity   pressure   J          rho
                10   5.530e-2   7.182e-2   6.909e-3   1.611e-2
                20   1.287e-2   2.068e-2   1.697e-3   4.678e-3
                40   3.170e-3   5.078e-3   4.238e-4   1.148e-3
                80   7.893e-4   1.250e-3   1.059e-4   2.823e-4
    local orders    2.10 2.02 2.01   1.80 2.03 2.02   2.03 2.00 2.00   1.78 2.03 2.02

    zeta = 2    10   5.927e-2   6.434e-2   6.882e-3   1.438e-2
                20   1.359e-2   1.807e-2   1.665e-3   4.041e-3
                40   3.335e-3   4.457e-3   4.149e-4   9.937e-4

The face density rho_f is the mean of the face's cells (balances/density.py).  With the
upwind cell's rho instead (``face_density = "upwind"``, here a wrong model) the mass
fluxes carry an O(h) error and every field falls towards first order: velocity 5.44e-2,
1.26e-2, 3.23e-3, 9.69e-4 (local orders 2.11, 1.97, 1.74), pressure 7.12e-2, 2.46e-2,
8.86e-3, 3.88e-3 (1.54, 1.47, 1.19), J 1.93, 1.78, 1.56, rho 1.49, 1.43, 1.17.

Wrong models are caught (n = 20, 40; the factor against the right model at n = 40):

* the upwind face density (above);
* f derived without the bulk term grad(lambda div v);
* chi derived per unit volume (as if J's balance were div(rho J v) = chi);
* zeta = 2 in f, 0 in the scene (a forgotten bulk viscosity).

Newton from rest converges at n = 10, 20 but stops (diverged-nan) at n = 40 and then needs
the pseudo-transient start (240 s); the studies here start each grid from the previous
one's solution.
"""

import numpy as np
import pytest
import sympy as sp

from conftest import observed_order
from fipymodel.verification.manufactured_compressible import (
    BULK_ZETA, CORE, DELTA, J0, K, P0, compressible_errors, compressible_fields,
    compressible_study)

NS = [10, 20, 40]
FIELDS = ("velocity", "pressure", "J", "rho")


def converged(errors: dict) -> dict:
    assert errors["reason"] == "converged"
    assert max(errors["residuals"].values()) < 1e-8
    return errors


@pytest.fixture(scope="module")
def study():
    return [converged(e) for e in compressible_study(NS)]


@pytest.fixture(scope="module")
def bulk_viscosity():
    return [converged(e) for e in compressible_study(NS, zeta=BULK_ZETA)]


def test_the_manufactured_fields_meet_the_mass_balance_and_the_open_faces():
    """div(rho v) = div(curl psi) = 0; on the inlet p = P0, J = J0 (so the inflow density
    is the law at p0, J0), on the outlet p = 0; at y = 0 and 1 the mass flux's first
    y-derivative, m_x, and the first and second y-derivatives of m_y, p and J vanish
    (dv/dn = 0, and div v = m . grad(1/rho) with its y-derivative zero, so the open
    faces' one-sided values of v, eta, rho and lambda div v are second order); the
    density varies by over 20 %."""
    (x, y), (mx, my), P, J = compressible_fields(CORE)
    assert sp.simplify(sp.diff(mx, x) + sp.diff(my, y)) == 0
    assert sp.simplify(P.subs(y, 1) - P0) == 0 and sp.simplify(P.subs(y, 0)) == 0
    assert sp.simplify(J.subs(y, 1) - J0) == 0
    for f, orders in ((mx, (0, 1)), (my, (1, 2)), (P, (1, 2)), (J, (1, 2))):
        for order in orders:
            for end in (0, 1):
                assert sp.simplify(sp.diff(f, y, order).subs(y, end)) == 0
    rho = sp.lambdify((x, y), sp.exp(P / K) * (1 + DELTA * (J0 - J) / (J0 - 1)), "numpy")
    X, Y = np.meshgrid(np.linspace(-0.5, 0.5, 41), np.linspace(0, 1, 41))
    values = rho(X, Y)
    assert values.max() / values.min() > 1.2 and values.min() > 0


def test_every_field_converges_at_second_order(study, bulk_viscosity):
    """Each halving cuts each error by at least 2^1.7 (the coarsest pair's pressure and rho
    1.78-1.83) and the last by 2^1.9; the n = 40 errors are small."""
    for errors in (study, bulk_viscosity):
        for name in FIELDS:
            e = [s[name] for s in errors]
            assert all(b < a * 2 ** -1.7 for a, b in zip(e, e[1:])), (name, e)
            assert observed_order(NS[1:], e[1:]) >= 1.9, (name, e)
        assert errors[-1]["velocity"] < 5e-3 and errors[-1]["J"] < 1e-3
        assert errors[-1]["pressure"] < 1e-2 and errors[-1]["rho"] < 2e-3


def test_an_upwind_face_density_is_caught(study):
    """With the upwind cell's rho_f the pressure and rho converge below 1.7 (n = 20, 40)
    and their n = 40 errors are over 1.5 times the package's."""
    wrong = [converged(e) for e in compressible_study(NS[1:], start=study[0]["solution"],
                                                      face_density="upwind")]
    for name in ("pressure", "rho"):
        assert observed_order(NS[1:], [e[name] for e in wrong]) < 1.7
        assert wrong[-1][name] > 1.5 * study[-1][name]


def test_a_force_without_the_bulk_term_is_caught(study):
    """f derived without grad(lambda div v), lambda = -2 J / 3: the solved flow (which has
    it) misses the exact one by several times the discretisation error."""
    wrong = converged(compressible_errors(NS[-1], start=study[1]["solution"], bulk=False))
    assert wrong["velocity"] > 3 * study[-1]["velocity"]
    assert wrong["pressure"] > 4 * study[-1]["pressure"]


def test_a_source_per_unit_volume_is_caught(study):
    """chi derived as if J's balance were div(rho J v) = chi: J misses by 20 x, the
    velocity (eta = J, rho(J)) by 5 x."""
    wrong = converged(compressible_errors(NS[-1], start=study[1]["solution"],
                                          per_mass=False))
    assert wrong["J"] > 20 * study[-1]["J"]
    assert wrong["velocity"] > 5 * study[-1]["velocity"]


def test_a_forgotten_bulk_viscosity_is_caught(bulk_viscosity):
    """f derived with zeta = 2, the scene's zeta 0: velocity and pressure miss by 5 x."""
    wrong = converged(compressible_errors(NS[-1], start=bulk_viscosity[1]["solution"],
                                          zeta=BULK_ZETA, scene_zeta=0.0))
    assert wrong["velocity"] > 5 * bulk_viscosity[-1]["velocity"]
    assert wrong["pressure"] > 5 * bulk_viscosity[-1]["pressure"]


@pytest.mark.slow
def test_the_second_order_holds_at_n_80(study):
    """n = 80: the local orders 40 -> 80 stay second order (>= 1.85); with the upwind
    rho_f those of pressure and rho are near 1 (0.9 ... 1.4)."""
    fine = converged(compressible_errors(80, start=study[-1]["solution"]))
    for name in FIELDS:
        assert observed_order([40, 80], [study[-1][name], fine[name]]) >= 1.85, name
    coarse, fine = (converged(e) for e in compressible_study(
        [40, 80], start=study[-1]["solution"], face_density="upwind"))
    for name in ("pressure", "rho"):
        assert 0.9 <= observed_order([40, 80], [coarse[name], fine[name]]) <= 1.4, name
