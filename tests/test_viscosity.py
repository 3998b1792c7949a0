"""Viscosity laws: values at the ends of the J range, derivatives, limits, bad input."""

import numpy as np
import pytest

import fipymodel as fm
from fipymodel.laws.viscosity import viscosity_law

J = np.linspace(1.0, 20.0, 77)


@pytest.mark.parametrize("name", ["exponential", "exponential-width"])
def test_exponential_laws_span_eta_star_to_eta0(name):
    law = viscosity_law(name, eta0=0.01, eta_star=0.1, lam=0.5)
    eta = law(J)
    assert eta[0] == pytest.approx(0.1, rel=1e-14)          # J = J* = 1: the maximum
    assert np.all(np.diff(eta) < 0) and np.all(eta > 0.01)  # decreasing toward eta0
    h = 1e-6
    fd = (law(J + h) - law(J - h)) / (2 * h)
    assert np.allclose(law.derivative("J", J), fd, rtol=1e-6, atol=1e-12)


def test_the_two_readings_of_lam_differ_as_documented():
    """exp(-lam (J-1)) vs exp(-(J-1)/lam): a larger lam lowers eta in the first
    reading and raises it in the second (at every J > 1)."""
    rate = [viscosity_law("exponential", eta0=0.01, eta_star=0.1, lam=v)(J[1:]) for v in (0.05, 0.2)]
    near = np.linspace(1.05, 1.8, 16)           # before exp(-(J-1)/0.05) underflows against eta0
    width = [viscosity_law("exponential-width", eta0=0.01, eta_star=0.1, lam=v)(near) for v in (0.05, 0.2)]
    assert np.all(rate[1] < rate[0]) and np.all(width[1] > width[0])
    # small width: eta0 away from J = 1 (the paper's "lam = 0" is constant eta0)
    small = viscosity_law("exponential-width", eta0=0.01, eta_star=0.1, lam=1e-3)(J[1:])
    assert np.allclose(small, 0.01, rtol=1e-12)


def test_width_law_needs_positive_lam():
    with pytest.raises(fm.ParameterError, match="lam=0.0 must be > 0"):
        fm.scene("paper", viscosity="exponential-width", lam=0.0)


def test_a_callable_laws_derivative_is_the_exact_one_to_second_order():
    """A Python callable eta(J) is differentiated by central differences with the step
    1e-6 max(|J|, 1): for eta = 0.05 + 0.2 exp(-0.3 J) the error is the O(eps^2) term,
    eta''' eps^2 / 6 ~ 1e-14 of d eta/dJ, plus rounding (1e-16 / eps ~ 1e-10 relative);
    the Newton Jacobian of a user law is this derivative (its solved answer does not
    depend on it, so only a direct check can hold it)."""
    law = viscosity_law(lambda J: 0.05 + 0.2 * np.exp(-0.3 * J))
    exact = -0.06 * np.exp(-0.3 * J)
    assert np.abs(law.derivative("J", J) / exact - 1).max() < 1e-7
    thermal = fm.Model(fm.scene("paper-thermal", n=10, beta=0.5,
                                viscosity=lambda J: 0.05 + 0.2 * np.exp(-0.3 * J))).flow.viscosity
    T = np.linspace(0.0, 2.0, J.size)
    assert np.abs(thermal.derivative("J", J, T) / (exact * np.exp(-0.5 * T)) - 1).max() < 1e-7
    assert np.abs(thermal.derivative("T", J, T) / (-0.5 * thermal(J, T)) - 1).max() < 1e-12
