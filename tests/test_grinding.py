"""Microinertia transport, variable viscosity and the coupled steady solve."""

import numpy as np
import pytest
from scipy.integrate import quad

import fipymodel as fm
from conftest import observed_order
from fipymodel.balances.base import StepContext
from fipymodel.solvers.newton import solve_newton
from fipymodel.solvers.newton_system import assemble
from fipymodel.verification.exact import characteristic_J
from fipymodel.output.dataset import state_dataset
from fipymodel.laws.viscosity import viscosity_law


def solve_state(scene, **model_kw):
    model = fm.Model(scene, **model_kw)
    state, info = fm.solve_steady(model)
    assert info.reason == "converged"
    return model, state, info


# -- characteristic solution (docs/model.md section 8) ------------------------------

def characteristic_error(n, scheme):
    """Relative L1 error of J (all cells, wall boundary layer included).

    Straight channel, p0 = 1, constant viscosity (one-way coupling): p = p0 y,
    vy = -(p0 + g)(L^2 - x^2) / (2 eta0), and along each vertical streamline
    J = 1 + (J0 - 1) exp(-alpha p0 (H^2 - y^2) / (2 |vy(x)|)).
    """
    sc = fm.scene("channel", n=n, p0=1.0, grinding="compression-only", viscosity="constant",
                  eta0=1.0, scheme=scheme, max_iterations=500)
    model, state, _ = solve_state(sc)
    x, y = (np.asarray(c) for c in model.grid.mesh.cellCenters)
    exact = characteristic_J(x, y, p0=sc.p0, g=sc.g, eta=sc.eta0, alpha=sc.alpha, J0=sc.J0)
    return np.abs(state["J"] - exact).sum() / np.abs(exact).sum()


def test_characteristic_solution_upwind_first_order():
    ns = [40, 80, 160]
    errors = [characteristic_error(n, "upwind") for n in ns]
    assert observed_order(ns, errors) >= 0.9
    assert errors[-1] < 0.02


def test_tvd_is_more_accurate_than_upwind():
    for n in (20, 40):
        assert characteristic_error(n, "tvd") < 0.3 * characteristic_error(n, "upwind")
    ns = [20, 40, 80]
    assert observed_order(ns, [characteristic_error(n, "tvd") for n in ns]) >= 1.5


# -- variable viscosity with J frozen as a function of x -----------------------

def frozen_J(x, y):
    return 1.0 + 19.0 * (x / 0.5) ** 2 + 0.0 * y


def test_frozen_J_channel_matches_exact_profile_second_order():
    """vy(x) = -(q + g) int_{|x|}^{L} s / eta(J(s)) ds for J = J(x) only."""
    law = viscosity_law("exponential", eta0=0.5, eta_star=2.0, lam=0.3)
    errors, ns = [], [10, 20, 40]
    for n in ns:
        sc = fm.scene("channel", n=n, viscosity="exponential", eta0=0.5, eta_star=2.0, lam=0.3,
                      p0=0.5, J_field=frozen_J)
        model, state, _ = solve_state(sc)
        assert model.flow.transpose_term and model.balance("microinertia") is None
        x = np.asarray(model.grid.mesh.cellCenters[0])
        q = sc.p0 / sc.H
        prof = {xi: quad(lambda s: s / law(frozen_J(s, 0.0)), abs(xi), sc.L)[0]
                for xi in np.unique(np.round(x, 12))}
        exact = -(q + sc.g) * np.array([prof[xi] for xi in np.round(x, 12)])
        errors.append(np.linalg.norm(state["vy"] - exact) / np.linalg.norm(exact))
    assert errors[1] < 0.01
    assert observed_order(ns, errors) >= 1.8


# -- the paper scene -----------------------------------------------------------

@pytest.fixture(scope="module")
def paper50():
    return solve_state(fm.scene("paper", n=50))


def test_J_bounds_compression_only(paper50):
    model, state, _ = paper50
    assert state["J"].min() >= 1 - 1e-9 and state["J"].max() <= model.scene.J0 + 1e-9


@pytest.mark.slow
def test_J_bounds_compression_only_n100():
    model, state, _ = solve_state(fm.scene("paper", n=100))
    assert state["J"].min() >= 1 - 1e-9 and state["J"].max() <= 20 + 1e-9


def inverted_funnel(x, y):
    """The paper funnel upside down: a hopper fed through a 0.4 wide slot on top."""
    return fm.Funnel().contains(x, 1.0 - y)


def fraction_outside(ds):
    """Fraction of the medium's cells with J outside [1, J0], counted from the fields."""
    J = ds["J"].values[ds["mask"].values == 1]
    return np.mean((J < 1 - 1e-9) | (J > ds.attrs["J0"] + 1e-9))


def test_literal_law_reports_cells_outside_bounds():
    """Under tension the literal law grows J: J - 1 = (J0 - 1) exp(alpha |p| t) along a
    streamline.  In the paper funnel tension occurs only at the outlet corners, where J
    is already near 1, so no cell leaves [1, J0]; in the inverted funnel gravity pulls
    the wide part away from the narrow inlet (p < 0 in 98 % of the cells) and J rises
    above J0 in 95 % of them (measured at n = 30: max J = 187).  Stokes: with inertia
    this hopper has no steady laminar state."""
    ds = fm.solve(fm.scene("paper", n=30, grinding="literal", mask=inverted_funnel,
                           inertia=False, p0=0.5))
    assert ds.attrs["converged"] == 1 and ds.attrs["projected_cells_last_iteration"] == 0
    assert ds.attrs["fraction_J_outside"] == fraction_outside(ds)
    assert ds.attrs["fraction_J_outside"] > 0.5 and ds.attrs["max_J"] > 2 * ds.attrs["J0"]
    p = ds["p"].values[ds["mask"].values == 1]
    assert ds.attrs["fraction_p_negative"] == pytest.approx(np.mean(p < 0)) and np.any(p < 0)


def test_paper_path_independence():
    """Coupled Newton and SIMPLEC reach the same fields, J included (n = 10:
    measured 1.2e-10 of each field's maximum; relaxation factors are varied in
    tests/test_flow.py::test_simplec_and_coupled_converge_to_the_same_fields)."""
    sc = fm.scene("paper", n=10, tolerance=1e-10, max_iterations=5000)
    _, ref, _ = solve_state(sc)
    for relax in (0.8,):
        _, s, _ = solve_state(sc.replace(solver="simplec", relax_velocity=relax))
        for a, b in ((ref["vx"], s["vx"]), (ref["vy"], s["vy"]), (ref["p"], s["p"]), (ref["J"], s["J"])):
            assert np.abs(a - b).max() <= 1e-6 * np.abs(a).max()


def test_matrix_changes_with_the_viscosity():
    """FiPy issue #1223 guard: a changed eta(J) must reach the assembled matrix."""
    model = fm.Model(fm.scene("paper", n=20))
    state = model.initial_state()
    A1 = model.disc.momentum(state, model.flow.eta_face(state)).A.copy()
    other = state.copy()
    other["J"][: model.disc.nc // 2] = 1.0
    A2 = model.disc.momentum(state, model.flow.eta_face(other)).A
    assert abs(A1 - A2).max() > 1e-3


def my_compression_only(J, p):
    return -1.575 * np.maximum(p, 0.0) * (J - 1.0)


def test_user_production_law_reproduces_the_built_in_one():
    """A callable chi(J, p) is linearised with its decreasing part implicit."""
    _, ref, _ = solve_state(fm.scene("paper", n=20))
    _, mine, _ = solve_state(fm.scene("paper", n=20, grinding=my_compression_only))
    assert np.abs(mine["J"] - ref["J"]).max() <= 1e-6 * ref["J"].max()
    assert np.abs(mine["vy"] - ref["vy"]).max() <= 1e-6 * np.abs(ref["vy"]).max()


def wrong_sign(alpha):
    """chi = +alpha max(p, 0) (J - 1): compression *grows* J (a sign error in a user law)."""
    def law(J, p):
        return alpha * np.maximum(p, 0.0) * (J - 1.0)
    law.__name__ = f"wrong_sign_{alpha:g}"
    return law


def test_wrong_sign_user_law_is_reported_not_clipped():
    """A user law is not projected (nothing is known of its J): with a weak wrong-sign law
    a steady state exists with J > J0 everywhere (measured at n = 20: max J = 95) and is
    reported.  At alpha = 10 (the paper's is 1.575) every trial step of the second
    correction overflows (measured: J of the last trial in [-5.3e5, 6.0e5]; at 3, 5 and
    20 at the second too, at 3.15 at the fifth) and the solve stops as diverged-nan,
    naming J's range.  At the paper's alpha the discrete J equation has no
    positive solution either (in the slow cells by the walls production outruns
    transport), but a coupled Newton path whose every GMRES converges wanders about 30
    iterations first, and which stop comes first depends on round-off: diverged-nan at
    23, 27 or 30 and diverged-stalled (30 iterations without halving the best residual)
    at 31, measured with one and two BLAS threads and the balance blocks' LUs in three
    orders.  Either is a stop by name; the bound, a quarter of the 200 iterations
    allowed, tells it from a wander to the iteration limit."""
    ds = fm.solve(fm.scene("paper", n=20, grinding=wrong_sign(0.3)))
    assert ds.attrs["converged"] == 1 and ds.attrs["projected_cells_last_iteration"] == 0
    assert ds.attrs["max_J"] > ds.attrs["J0"]
    assert ds.attrs["fraction_J_outside"] == fraction_outside(ds) > 0.9
    with pytest.raises(fm.SolverDivergedError) as err:
        fm.solve(fm.scene("paper", n=20, grinding=wrong_sign(10.0), continuation=False))
    assert err.value.reason == "diverged-nan" and err.value.iteration < 10
    assert "outside [1, J0=20]" in str(err.value)
    with pytest.raises(fm.SolverDivergedError) as err:
        fm.solve(fm.scene("paper", n=20, grinding=wrong_sign(1.575), continuation=False))
    assert err.value.reason in ("diverged-nan", "diverged-stalled") and err.value.iteration < 50


def test_converged_state_needs_no_projection_and_its_residuals_are_its_own():
    """The result reports the cells of J projected onto [1, J0] (none in the last step of
    a converged solve), and its residuals are those of the returned fields: evaluated
    afresh from them they meet the tolerance.  On the way a coupled step that would have
    moved J below 1 took the segregated J update instead (measured: one step, and no
    cell projected).  (Not to the last digit: the convection
    term of an evaluation uses the face fluxes the state arrives with, and each
    evaluation renews them; at convergence that changes the residuals by 5 %.)"""
    model = fm.Model(fm.scene("paper", n=20))
    state, info = fm.solve_steady(model)
    assert info.reason == "converged" and info.counters.projected_cells_last_iteration == 0
    assert info.counters.segregated_steps > 0           # the bounds test did act on the way
    again = assemble(model, state.copy(), StepContext()).residuals
    assert max(again.values()) <= model.scene.tolerance
    assert tuple(again.values()) == pytest.approx(tuple(info.residuals.values()), rel=0.1)
    ds = state_dataset(model, state, info)
    for key in ("projected_cells_last_iteration", "projected_cells_total", "damped_steps",
                "gmres_fallbacks", "segregated_steps", "nonfinite_trial_steps"):
        assert ds.attrs[key] == getattr(info.counters, key), key
    assert ds.attrs["linear_solves"] == info.linear.solves


def test_residuals_met_only_by_projection_are_not_convergence():
    """Bounds 1e-6 below the solution's largest J (about 19.92): the projected
    iterate meets the tolerances (the J residual's norm over all cells is 4.3e-9)
    but its 2 clipped cells are off their own equations by 2.5e-8 of their
    terms, above the tolerance 1e-8: not a solution."""
    model, state, _ = solve_state(fm.scene("paper", n=20))
    narrowed = fm.Model(fm.scene("paper", n=20))
    narrowed.balance("microinertia").bounds = (1.0, float(state["J"].max()) - 1e-6)
    with pytest.raises(fm.SolverDivergedError) as err:
        solve_newton(narrowed)
    assert err.value.reason == "diverged-bounds" and "projected" in str(err.value)
    assert max(err.value.residuals.values()) < 1e-8


def test_cells_clipped_within_the_tolerance_of_their_equations_are_converged():
    """Bounds 1e-7 below the largest J: the 2 clipped cells are off their own
    equations by 2.5e-9 of their terms (J off by 5e-9 of itself), below the
    tolerance 1e-8, so the clipped state is a solution to the tolerance."""
    model, state, _ = solve_state(fm.scene("paper", n=20))
    narrowed = fm.Model(fm.scene("paper", n=20))
    narrowed.balance("microinertia").bounds = (1.0, float(state["J"].max()) - 1e-7)
    clipped, report = solve_newton(narrowed)
    assert report.reason == "converged" and max(report.residuals.values()) < 1e-8
    assert report.counters.projected_cells_last_iteration == 2
    np.testing.assert_allclose(clipped["J"], state["J"], rtol=0, atol=1e-7 + 1e-9)


def test_tvd_undershoot_is_reported_not_clipped():
    """The van Leer deferred correction is not bounded in 2-D: in the channel at n = 40
    its converged J dips below 1 in 4 cells (by up to 1.3e-6).  J is not projected for
    this scheme, so the result shows it instead of clipping it away."""
    ds = fm.solve(fm.scene("channel", n=40, p0=1.0, grinding="compression-only",
                           viscosity="constant", eta0=1.0, scheme="tvd"))
    assert ds.attrs["converged"] == 1 and ds.attrs["projected_cells_total"] == 0
    assert ds.attrs["min_J"] < 1 - 1e-9
    cells = ds.attrs["number_of_cells"]
    assert ds.attrs["fraction_J_outside"] == fraction_outside(ds) == 4 / cells


def nan_above(threshold):
    """Compression-only grinding that returns NaN where p > threshold (a broken law)."""
    def broken_law(J, p):
        return np.where(p > threshold, np.nan, -1.575 * np.maximum(p, 0.0) * (J - 1.0))
    return broken_law


@pytest.mark.parametrize("threshold", [-1.0, 0.5])
def test_user_law_returning_nan_is_a_named_stop(threshold):
    """NaN from the law at the first guess (threshold -1) or on a later iterate (p > 0.5,
    reached on the way to max p = 0.70) stops the solve naming the law, without the
    pseudo-transient retry (a broken law stays broken)."""
    with pytest.raises(fm.SolverDivergedError) as err:
        fm.solve(fm.scene("paper", n=20, grinding=nan_above(threshold)))
    assert err.value.reason == "diverged-law"
    assert "'broken_law' returned nan" in str(err.value)
