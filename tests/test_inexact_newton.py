"""Inexact Newton: GMRES stops at the Eisenstat-Walker forcing term, the answer does not move.

The forcing term only decides how accurately each correction is solved; the
iteration still stops at the residual tolerance, so the answers of the exact
(GMRES to 1e-10) and inexact paths differ by less than the tolerance allows.
"""

import numpy as np
import pytest

import fipymodel as fm
import fipymodel.solvers.steady as steady
import fipymodel.solvers.transient as transient
from fipymodel.solvers.newton_system import ETA_MAX, ETA_MIN, STEP_FRACTION, forcing_term


def test_forcing_term_follows_the_convergence_rate():
    assert forcing_term(1e-3) == ETA_MAX                     # no previous residual
    assert forcing_term(float("nan"), 1.0) == ETA_MAX
    # linear convergence by 1/20 per iteration: 0.9 * 0.05^2 = 2.25e-3, capped
    assert forcing_term(5e-4, 1e-2) == ETA_MAX
    # quadratic convergence: 0.9 (1e-8 / 1e-4)^2 = 9e-9
    assert forcing_term(1e-8, 1e-4) == pytest.approx(9e-9)
    assert forcing_term(1e-20, 1.0) == ETA_MIN
    # the safeguard: eta may not fall faster than 0.9 eta_prev^2 while that is > 0.1
    # (0.9 * 0.5^2 = 0.225, then capped at ETA_MAX); below 0.1 it does not act
    assert forcing_term(1e-8, 1e-4, previous_eta=0.5) == ETA_MAX
    assert forcing_term(1e-8, 1e-4, previous_eta=0.3) == pytest.approx(9e-9)
    # near the tolerance the correction is solved exactly (it is likely the last one)
    assert forcing_term(5e-6, 1e-3, tolerance=1e-8) == ETA_MIN
    assert forcing_term(5e-4, 1e-2, tolerance=1e-8) == ETA_MAX
    # a time step's: a linear residual of STEP_FRACTION of the tolerance, in [ETA_MIN, ETA_MAX]
    assert forcing_term(5e-6, 1e-3, tolerance=1e-8, exact_last=False) == pytest.approx(
        STEP_FRACTION * 1e-8 / 5e-6)
    assert forcing_term(2e-8, 1e-3, tolerance=1e-8, exact_last=False) == ETA_MAX
    assert forcing_term(9.9e-6, 1e-3, tolerance=1e-8, exact_last=False) == pytest.approx(
        1.0101e-5, rel=1e-4)
    assert forcing_term(1e-4, 1e-3, tolerance=1e-8, exact_last=False) == ETA_MAX   # EW's


def _fields_difference(a, b, names=("vx", "vy", "p", "J")) -> float:
    return max(float(np.nanmax(np.abs(a[n] - b[n])) / np.nanmax(np.abs(a[n]))) for n in names)


def test_steady_inexact_and_exact_answers_agree(monkeypatch):
    """paper n = 20: both to residuals 1e-8; measured difference 2e-9 (n = 100: 4e-9)."""
    scene = fm.scene("paper", n=20)
    inexact = fm.solve(scene)
    real = steady.solve_newton
    monkeypatch.setattr(steady, "solve_newton", lambda *a, **k: real(*a, inexact=False, **k))
    exact = fm.solve(scene)
    assert inexact.attrs["converged"] and exact.attrs["converged"]
    assert _fields_difference(inexact, exact) < 1e-7
    assert inexact.attrs["linear_krylov_iterations"] < exact.attrs["linear_krylov_iterations"]


def test_transient_inexact_steps_keep_the_step_sequence(monkeypatch):
    """paper-startup n = 10 to t = 0.16: the same steps; snapshots within 1e-7
    (measured at n = 50 to t = 120: 1.4e-8, two more Newton iterations in 78)."""
    scene = fm.scene("paper-startup", n=10, dt=0.01, t_end=0.16, snapshots=(0.04, 0.16))
    inexact = fm.solve(scene)
    real = transient.implicit_euler_step
    monkeypatch.setattr(transient, "implicit_euler_step",
                        lambda *a, **k: real(*a, inexact=False, **k))
    exact = fm.solve(scene)
    assert inexact.attrs["steps"] == exact.attrs["steps"]
    for k in range(inexact.sizes["time"]):
        assert _fields_difference(inexact.isel(time=k), exact.isel(time=k)) < 1e-7


def test_a_time_steps_last_corrections_are_not_solved_exactly(monkeypatch):
    """paper-startup n = 20 to t = 0.16: near each step's answer GMRES stops at a
    hundredth of the tolerance, not at 1e-10: the same steps and Newton iterations,
    fewer GMRES iterations (measured 100 against 143), snapshots within 1e-7
    (measured 1.6e-8)."""
    scene = fm.scene("paper-startup", n=20, dt=0.01, t_end=0.16, snapshots=(0.04, 0.16))
    fraction = fm.solve(scene)
    real = transient.forcing_term
    monkeypatch.setattr(transient, "forcing_term",
                        lambda *a, **k: real(*a, **{**k, "exact_last": True}))
    exact_last = fm.solve(scene)
    for key in ("steps", "iterations"):
        assert fraction.attrs[key] == exact_last.attrs[key]
    assert (fraction.attrs["linear_krylov_iterations"]
            < 0.8 * exact_last.attrs["linear_krylov_iterations"])
    for k in range(fraction.sizes["time"]):
        assert _fields_difference(fraction.isel(time=k), exact_last.isel(time=k)) < 1e-7
