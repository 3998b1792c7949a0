"""Microinertia transport, variable viscosity and the coupled steady solve."""

import numpy as np
import pytest
from scipy.integrate import quad

import fipymodel as fm
from conftest import observed_order
from fipymodel.exact import characteristic_J


def solve_state(scene, **model_kw):
    model = fm.Model(scene, **model_kw)
    state, info = fm.solve_steady(model)
    assert info["reason"] == "converged"
    return model, state, info


# -- characteristic solution (MODEL.md section 8) ------------------------------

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
    return np.abs(state.J - exact).sum() / np.abs(exact).sum()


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
    law = fm.viscosity.viscosity_law("exponential", eta0=0.5, eta_star=2.0, lam=0.3)
    errors, ns = [], [10, 20, 40]
    for n in ns:
        sc = fm.scene("channel", n=n, viscosity="exponential", eta0=0.5, eta_star=2.0, lam=0.3,
                      p0=0.5, J_field=frozen_J)
        model, state, _ = solve_state(sc)
        assert model.variable_viscosity and model.micro is None
        x = np.asarray(model.grid.mesh.cellCenters[0])
        q = sc.p0 / sc.H
        prof = {xi: quad(lambda s: s / law(frozen_J(s, 0.0)), abs(xi), sc.L)[0]
                for xi in np.unique(np.round(x, 12))}
        exact = -(q + sc.g) * np.array([prof[xi] for xi in np.round(x, 12)])
        errors.append(np.linalg.norm(state.w - exact) / np.linalg.norm(exact))
    assert errors[1] < 0.01
    assert observed_order(ns, errors) >= 1.8


# -- the paper scene -----------------------------------------------------------

@pytest.fixture(scope="module")
def paper50():
    return solve_state(fm.scene("paper", n=50))


def test_J_bounds_compression_only(paper50):
    model, state, _ = paper50
    assert state.J.min() >= 1 - 1e-9 and state.J.max() <= model.scene.J0 + 1e-9


@pytest.mark.slow
def test_J_bounds_compression_only_n100():
    model, state, _ = solve_state(fm.scene("paper", n=100))
    assert state.J.min() >= 1 - 1e-9 and state.J.max() <= 20 + 1e-9


def test_literal_law_reports_cells_outside_bounds():
    ds = fm.solve(fm.scene("paper", n=50, grinding="literal"))
    J = ds["J"].values[ds["mask"].values == 1]
    outside = np.mean((J < 1 - 1e-9) | (J > 20 + 1e-9))
    assert ds.attrs["fraction_J_outside"] == pytest.approx(outside)
    p = ds["p"].values[ds["mask"].values == 1]
    assert ds.attrs["fraction_p_negative"] == pytest.approx(np.mean(p < 0)) and np.any(p < 0)


def test_paper_path_independence():
    """Coupled Newton and SIMPLEC (two relaxation factors) reach the same fields."""
    sc = fm.scene("paper", n=20, tolerance=1e-10, max_iterations=5000)
    _, ref, _ = solve_state(sc)
    for relax in (0.8, 0.9):
        _, s, _ = solve_state(sc.replace(solver="simplec", relax_velocity=relax))
        for a, b in ((ref.u, s.u), (ref.w, s.w), (ref.p, s.p), (ref.J, s.J)):
            assert np.abs(a - b).max() <= 1e-6 * np.abs(a).max()


def test_matrix_changes_with_the_viscosity():
    """FiPy issue #1223 guard: a changed eta(J) must reach the assembled matrix."""
    model = fm.Model(fm.scene("paper", n=20))
    state = model.initial_state()
    A1 = model.disc.momentum(state, model.eta_face(state.J)).A.copy()
    J2 = state.J.copy()
    J2[: model.disc.nc // 2] = 1.0
    A2 = model.disc.momentum(state, model.eta_face(J2)).A
    assert abs(A1 - A2).max() > 1e-3


def my_compression_only(J, p):
    return -1.575 * np.maximum(p, 0.0) * (J - 1.0)


def test_user_production_law_reproduces_the_built_in_one():
    """A callable chi(J, p) is linearised with its decreasing part implicit."""
    _, ref, _ = solve_state(fm.scene("paper", n=20))
    _, mine, _ = solve_state(fm.scene("paper", n=20, grinding=my_compression_only))
    assert np.abs(mine.J - ref.J).max() <= 1e-6 * ref.J.max()
    assert np.abs(mine.w - ref.w).max() <= 1e-6 * np.abs(ref.w).max()
