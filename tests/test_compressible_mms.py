"""Manufactured solution of the compressible medium on the open funnel
(fipymodel.verification.manufactured_compressible): div(rho v) = 0, Stokes with the bulk
term grad(lambda div v) and the weight rho g, div(rho J v) = rho chi with J solved (TVD),
rho = exp(p/K) (1 + delta (J0 - J)/(J0 - 1)), K = 3, delta = 0.3, J0 = 2 (rho from 1.19
to 1.47), eta = J; rho v = curl psi in the core |x| < L0 = 0.4; p = p0 on the inlet and
0 on the outlet (the exact values: the pressure level is the exact one, measured as it
is, not mean-free).

Measured (coupled Newton; relative L2 errors at the cell centres):

    zeta = 0     n   velocity   pressure   J          rho
                10   5.436e-2   7.124e-2   7.375e-3   1.627e-2
                20   1.263e-2   2.455e-2   1.929e-3   5.781e-3
                40   3.231e-3   8.861e-3   5.609e-4   2.152e-3
                80   9.690e-4   3.877e-3   1.903e-4   9.573e-4
    local orders    2.11 1.97 1.74   1.54 1.47 1.19   1.93 1.78 1.56   1.49 1.43 1.17

    zeta = 2    10   5.822e-2   6.636e-2   7.571e-3   1.552e-2
                20   1.314e-2   2.438e-2   1.990e-3   5.883e-3
                40   3.158e-3   9.702e-3   5.972e-4   2.407e-3

The face density rho_f is the upwind cell's (balances/density.py: first order where rho
varies), so the mass fluxes carry an O(h) error and every field is first order in the
limit: the local orders fall towards 1 (pressure and rho 1.19, 1.17 at n = 80; velocity
still 1.74, its O(h) part smaller).  With rho_f the face average (monkeypatched here, its
Jacobian too) the same problem converges at second order: velocity 3.170e-3, pressure
5.078e-3, J 4.238e-4, rho 1.148e-3 at n = 40 (from 1.287e-2, 2.068e-2, 1.697e-3,
4.678e-3 at n = 20: orders 2.02, 2.03, 2.00, 2.03) and 7.893e-4, 1.250e-3, 1.059e-4,
2.823e-4 at n = 80 (2.01, 2.02, 2.00, 2.02), so the manufactured problem and the rest of
the discretisation are second order and the first order is rho_f's.

Wrong models are caught (n = 20, 40; the factor against the right model at n = 40):

* f derived without the bulk term grad(lambda div v): velocity 1.88e-2, 1.51e-2 (4.7 x),
  pressure 5.73e-2, 5.60e-2 (6.3 x);
* chi derived per unit volume (as if J's balance were div(rho J v) = chi): J 3.82e-2,
  3.91e-2 (70 x), velocity 5.58e-2, 4.91e-2 (15 x);
* zeta = 2 in f, 0 in the scene (a forgotten bulk viscosity): velocity 3.38e-2, 3.27e-2
  (10 x), pressure 0.121, 0.123 (12.6 x).

Newton from rest converges at n = 10, 20 but stops (diverged-nan) at n = 40 and then needs
the pseudo-transient start (240 s); the studies here start each grid from the previous
one's solution.
"""

import numpy as np
import pytest
import scipy.sparse as sps
import sympy as sp

from conftest import observed_order
from fipymodel.balances.density import CompressibleMedium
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
def upwind():
    return [converged(e) for e in compressible_study(NS)]


@pytest.fixture(scope="module")
def bulk_viscosity():
    return [converged(e) for e in compressible_study(NS, zeta=BULK_ZETA)]


def central_face_density(monkeypatch):
    """rho_f the average of the face's cells (the boundary's on inflow faces), and its
    Jacobian: the second-order face density the upwind one is measured against."""
    def weights(self, flux):
        _, inflow = self.upwind(flux)
        nf = flux.size
        half = np.where(inflow, 0.0, 0.5)           # a boundary face: id1 = id0, 0.5 + 0.5
        return sps.csr_matrix((np.concatenate([half, half]),
                               (np.tile(np.arange(nf), 2), np.concatenate([self.id0, self.id1]))),
                              shape=(nf, self.disc.nc))

    def face_rho(self, state, flux):
        _, inflow = self.upwind(flux)
        return np.where(inflow, self.boundary_rho, weights(self, flux) @ self.rho(state))

    def face_rho_jacobian(self, state, flux):
        W = weights(self, flux)
        return {f: (W @ sps.diags(d)).tocsr() for f, d in self.derivatives(state).items()}

    monkeypatch.setattr(CompressibleMedium, "face_rho", face_rho)
    monkeypatch.setattr(CompressibleMedium, "face_rho_jacobian", face_rho_jacobian)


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


def test_every_field_converges_at_least_at_first_order(upwind, bulk_viscosity):
    """First order is what the upwind face density rho_f justifies; each refinement at
    least halves each error (h^0.9 per halving) and the fit over 10 ... 40 is >= 1."""
    for study in (upwind, bulk_viscosity):
        for name in FIELDS:
            e = [s[name] for s in study]
            assert all(b < a * 2 ** -0.9 for a, b in zip(e, e[1:])), (name, e)
            assert observed_order(NS, e) >= 1.0, (name, e)
        assert study[-1]["velocity"] < 1e-2 and study[-1]["J"] < 1e-2
        assert study[-1]["pressure"] < 2e-2 and study[-1]["rho"] < 1e-2


def test_the_upwind_face_density_limits_the_order(upwind, monkeypatch):
    """With rho_f the face average, velocity, pressure, J and rho converge at second order
    (n = 20, 40); with the upwind rho_f the pressure and rho converge below 1.7, and their
    n = 40 errors are over 1.5 times the second-order ones."""
    central_face_density(monkeypatch)
    central = [converged(e) for e in compressible_study(NS[1:], start=upwind[0]["solution"])]
    for name in FIELDS:
        assert observed_order(NS[1:], [e[name] for e in central]) >= 1.9, name
    for name in ("pressure", "rho"):
        assert observed_order(NS[1:], [e[name] for e in upwind[1:]]) < 1.7
        assert upwind[-1][name] > 1.5 * central[-1][name]


def test_a_force_without_the_bulk_term_is_caught(upwind):
    """f derived without grad(lambda div v), lambda = -2 J / 3: the solved flow (which has
    it) misses the exact one by several times the discretisation error."""
    wrong = converged(compressible_errors(NS[-1], start=upwind[1]["solution"], bulk=False))
    assert wrong["velocity"] > 3 * upwind[-1]["velocity"]
    assert wrong["pressure"] > 4 * upwind[-1]["pressure"]


def test_a_source_per_unit_volume_is_caught(upwind):
    """chi derived as if J's balance were div(rho J v) = chi: J misses by 20 x, the
    velocity (eta = J, rho(J)) by 5 x."""
    wrong = converged(compressible_errors(NS[-1], start=upwind[1]["solution"],
                                          per_mass=False))
    assert wrong["J"] > 20 * upwind[-1]["J"]
    assert wrong["velocity"] > 5 * upwind[-1]["velocity"]


def test_a_forgotten_bulk_viscosity_is_caught(bulk_viscosity):
    """f derived with zeta = 2, the scene's zeta 0: velocity and pressure miss by 5 x."""
    wrong = converged(compressible_errors(NS[-1], start=bulk_viscosity[1]["solution"],
                                          zeta=BULK_ZETA, scene_zeta=0.0))
    assert wrong["velocity"] > 5 * bulk_viscosity[-1]["velocity"]
    assert wrong["pressure"] > 5 * bulk_viscosity[-1]["pressure"]


@pytest.mark.slow
def test_the_first_order_shows_at_n_80(upwind, monkeypatch):
    """n = 80: the upwind rho_f's local orders 40 -> 80 for pressure and rho near 1
    (0.9 ... 1.4); with the face average they stay second order (>= 1.85)."""
    fine = converged(compressible_errors(80, start=upwind[-1]["solution"]))
    for name in ("pressure", "rho"):
        assert 0.9 <= observed_order([40, 80], [upwind[-1][name], fine[name]]) <= 1.4
    for name in ("velocity", "J"):
        assert observed_order([40, 80], [upwind[-1][name], fine[name]]) >= 0.9
    central_face_density(monkeypatch)
    coarse, fine = (converged(e) for e in
                    compressible_study([40, 80], start=upwind[-1]["solution"]))
    for name in FIELDS:
        assert observed_order([40, 80], [coarse[name], fine[name]]) >= 1.85, name
