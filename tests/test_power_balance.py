"""The steady power balance (docs/model.md section 10, fipymodel.verification.power_balance):
int Phi dV = gravity + open-boundary tractions - kinetic-energy outflow (+ spin terms).

Measured relative imbalance |supplied - int Phi| / int Phi (coupled Newton, converged):

    scene                        n = 20   n = 40   n = 50   n = 80   n = 100   order
    paper (inertia)              1.186e-1 5.323e-2 4.182e-2          2.043e-2  1.16, 1.03
    paper, inertia = false       6.841e-2 2.691e-2 2.048e-2          9.438e-3  1.35, 1.12
    paper-micropolar (s = 4e-6)  1.224e-1 5.305e-2 4.119e-2          1.953e-2  1.21, 1.08
    funnel-newtonian (eta = 1)   6.702e-2 2.550e-2          1.037e-2           1.35
    channel (Poiseuille)         7.519e-3 1.876e-3                             2.00
    channel-thermal, beta = 1    5.997e-3 1.465e-3                             2.03
    channel-micropolar, half-    6.939e-3 1.732e-3          4.328e-4           2.00
      vorticity walls
    channel-micropolar, s = 3,   1.362e-2 3.350e-3          7.999e-4           2.04
      zero inlet, grinding

(orders over n = 20-40 and 50-100 on the paper funnel, else over every n listed).

First order on the funnel, with supplied > int Phi: upwind convection
dissipates what Phi does not count (sum |F| |dv|^2 / 2 over the interior faces
is 32-38 % of the paper's imbalance at n = 20 ... 50), and the rest, like the
Stokes funnel's, comes from the stair-stepped walls and the corners (the
straight channel, with neither, is second order).  The terms matter: without
gravity the imbalance is O(1), without the kinetic-energy outflow 8 times the
full one at n = 40 and 20 times at n = 100; without the viscous open-boundary
traction (5-6 % of int Phi) or, at constant eta, the normal viscous stress of
the Laplacian form's do-nothing outlet, it stops falling with n
(funnel-newtonian without the latter: 3.9e-2, 1.5e-2, 2.5e-2, 3.1e-2, 3.9e-2,
4.3e-2 at n = 20, 40, 50, 60, 80, 100, tending to 6 % by a fit a + b h).  The
spin traction (0.2-0.3 % of int Phi on the funnels) is below the
discretisation error in every scene tried and is not checked separately.
"""

import dataclasses
import functools

import pytest

import fipymodel as fm
from conftest import observed_order
from fipymodel.verification.power_balance import PowerBalance, power_balance

#: a micropolar channel whose spin inertia matters: omega develops from the
#: zero inlet while J is ground (p0 = 1 gives p > 0), so the spin kinetic
#: energy outflow (0.7 % of int Phi) and int s omega^2 chi / 2 (-0.5 %) do not cancel
SPIN_INERTIA = dict(s=3.0, alpha=0.5, spin_inlet="zero", grinding="compression-only", p0=1.0)


@functools.lru_cache(maxsize=None)
def balance(name: str, n: int, **changes) -> PowerBalance:
    """The power balance of the converged steady state of scene ``name`` at ``n``."""
    model = fm.Model(fm.scene(name, n=n, **changes))
    state, report = fm.solve_steady(model)
    assert report.reason == "converged"
    return power_balance(model, state)


def without(b: PowerBalance, *terms: str) -> float:
    """The relative imbalance with ``terms`` left out."""
    return dataclasses.replace(b, **{t: 0.0 for t in terms}).relative_imbalance


@pytest.mark.parametrize("name, inertia, order, bound", [
    ("paper", True, 0.9, 0.06),               # measured 1.16, 5.32e-2 at n = 40
    ("paper", False, 1.1, 0.03),              # measured 1.35, 2.69e-2
    ("paper-micropolar", True, 0.9, 0.065),   # measured 1.21, 5.30e-2 (the slow test: n = 100)
], ids=["inertia", "stokes", "micropolar"])
def test_funnel_imbalance_falls_at_first_order(name, inertia, order, bound):
    b20, b40 = balance(name, 20, inertia=inertia), balance(name, 40, inertia=inertia)
    assert b40.kinetic_outflow > 0 if inertia else b40.kinetic_outflow == 0
    assert observed_order((20, 40), [b20.relative_imbalance, b40.relative_imbalance]) >= order
    assert b40.relative_imbalance < bound


def test_leaving_out_gravity_or_kinetic_energy_breaks_the_balance():
    b = balance("paper", 40, inertia=True)
    assert b.relative_imbalance < 0.06
    assert without(b, "gravity") > 1.0                              # measured 1.34
    assert without(b, "kinetic_outflow") > 5 * b.relative_imbalance  # measured 0.44, 8.3x


def test_constant_viscosity_funnel_needs_the_laplacian_forms_normal_stress():
    """funnel-newtonian (constant eta: no transposed term) at n = 20, 40, 80:
    measured 6.70e-2, 2.55e-2, 1.04e-2 (order 1.35); without the normal viscous
    stress (4.9 % of int Phi at n = 80) or the viscous traction (5.2 %) the
    imbalance grows from n = 40 to 80."""
    bs = [balance("funnel-newtonian", n) for n in (20, 40, 80)]
    assert all(b.normal_viscous > 0 for b in bs)
    assert observed_order((20, 40, 80), [b.relative_imbalance for b in bs]) >= 1.1
    assert bs[-1].relative_imbalance < 0.012
    for term in ("normal_viscous", "viscous"):
        assert without(bs[2], term) > without(bs[1], term)
        assert without(bs[2], term) > 3 * bs[2].relative_imbalance


def test_the_transposed_term_leaves_no_normal_viscous_stress():
    """With the transposed term (variable eta) the face values p = p_open,
    dv/dn = 0 hold the medium's own traction: no extra normal stress."""
    assert balance("paper", 20, inertia=True).normal_viscous == 0.0


def test_straight_channel_balances_at_second_order():
    """Plane Poiseuille flow (no stair steps, no outlet corners): measured
    7.52e-3, 1.88e-3, order 2.00; the power is gravity's alone."""
    bs = [balance("channel", n) for n in (20, 40)]
    assert observed_order((20, 40), [b.relative_imbalance for b in bs]) >= 1.9
    assert abs(bs[1].viscous) < 1e-12 and bs[1].pressure == 0.0


def test_heated_channel_balances_with_the_energy_balances_dissipation():
    """channel-thermal with beta = 1, Ec = 0.5: eta = exp(-T) varies, int Phi is
    the energy balance's (7.99e-2 at n = 20, above the cold channel's 6.84e-2:
    the thinner medium flows faster); measured 2.54e-2, 6.00e-3 at n = 10, 20
    (order 2.08)."""
    bs = [balance("channel-thermal", n, beta=1.0, Ec=0.5) for n in (10, 20)]
    assert observed_order((10, 20), [b.relative_imbalance for b in bs]) >= 1.8
    assert bs[1].dissipation > 1.1 * balance("channel", 20).dissipation


def test_half_vorticity_walls_supply_couple_stress_power():
    """channel-micropolar with omega = curl(v)/2 on the walls: the couple
    stress gamma omega d omega/dn is 7.7 % of int Phi; measured imbalance
    6.94e-3, 1.73e-3 (order 2.00)."""
    bs = [balance("channel-micropolar", n, spin_walls="half-vorticity") for n in (20, 40)]
    assert observed_order((20, 40), [b.relative_imbalance for b in bs]) >= 1.9
    assert bs[1].couple_stress > 0.05 * bs[1].dissipation
    assert without(bs[1], "couple_stress") > 20 * bs[1].relative_imbalance   # measured 43x


def test_spin_inertia_terms_close_the_balance():
    """SPIN_INERTIA at n = 20, 40, 80: measured 1.36e-2, 3.35e-3, 8.00e-4
    (order 2.04); at n = 80 leaving out the spin kinetic-energy outflow gives
    9.4x, leaving out int s omega^2 chi / 2 7.6x the imbalance, and the
    pressure power -p0 oint v . n is 53 % of int Phi."""
    bs = [balance("channel-micropolar", n, **SPIN_INERTIA) for n in (20, 40, 80)]
    assert observed_order((20, 40, 80), [b.relative_imbalance for b in bs]) >= 1.9
    b = bs[-1]
    assert b.spin_kinetic_outflow > 0 and b.spin_production < 0
    assert without(b, "spin_kinetic_outflow") > 5 * b.relative_imbalance
    assert without(b, "spin_production") > 5 * b.relative_imbalance
    assert without(b, "pressure") > 0.5            # the inlet's p0 = 1: 53 % of int Phi


def test_moving_walls_are_refused():
    model = fm.Model(fm.scene("cavity", n=10))
    with pytest.raises(ValueError, match="walls at rest"):
        power_balance(model, model.initial_state())


# -- the grids: n = 50 and 100 (about 40 s) ------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("name, changes, order, bound", [
    ("paper", {}, 0.8, 0.025),                        # measured 1.03, 2.04e-2 at n = 100
    ("paper", {"inertia": False}, 0.9, 0.012),        # measured 1.12, 9.44e-3
    ("paper-micropolar", {}, 0.85, 0.024),            # measured 1.08, 1.95e-2
], ids=["paper", "paper-stokes", "paper-micropolar"])
def test_funnel_imbalance_at_n_50_and_100(name, changes, order, bound):
    b50, b100 = balance(name, 50, **changes), balance(name, 100, **changes)
    assert observed_order((50, 100), [b50.relative_imbalance, b100.relative_imbalance]) >= order
    assert b100.relative_imbalance < bound
    # without the viscous open-boundary traction the imbalance grows
    # (paper: 1.25e-2 -> 3.93e-2; Stokes: 2.3e-2 -> 3.9e-2)
    assert without(b100, "viscous") > without(b50, "viscous")
    assert without(b100, "gravity") > 0.5         # O(1): measured 1.34, 0.95, 1.28
    if changes.get("inertia", True):
        assert without(b100, "kinetic_outflow") > 10 * b100.relative_imbalance


@pytest.mark.parametrize("name, bound, order", [("pipe", 1.5e-3, 1.9),
                                                ("pipe-micropolar", 3.5e-3, 1.9),
                                                ("cone-crusher", 0.06, 0.9)])
def test_the_power_balance_of_a_round_crusher(name, bound, order):
    """The power balance with FiPy's r-weighted areas and volumes and the hoop parts of
    Phi ((v_r/r)^2, gamma (omega/r)^2): measured relative imbalances at n = 20, 40: pipe
    4.87e-3, 1.24e-3 (order 1.97), micropolar pipe 1.14e-2, 2.92e-3 (1.97), cone crusher
    0.104, 0.052 (1.00, as the plane paper funnel's 0.119, 0.053: the stair-stepped walls)."""
    imbalances = [balance(name, n).relative_imbalance for n in (20, 40)]
    assert imbalances[1] < bound
    assert observed_order([20, 40], [abs(i) for i in imbalances]) >= order
