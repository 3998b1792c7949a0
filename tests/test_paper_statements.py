"""The paper's qualitative statements (MODEL.md section 7) as numeric criteria.

Checked on the ``paper`` scene at n = 50 (eta0 = 0.01, eta_star = 0.1).
Each criterion is stated in its test's docstring with the reason for the
threshold.
"""

import numpy as np
import pytest

import fipymodel as fm


def solve(**kw):
    model = fm.Model(fm.scene("paper", n=50, **kw))
    state, info = fm.solve_steady(model)
    assert info["reason"] == "converged"
    return model, state


@pytest.fixture(scope="module")
def paper():
    return solve()


@pytest.fixture(scope="module")
def constant_eta0():
    return solve(viscosity="constant")


def cells(model):
    return (np.asarray(c) for c in model.grid.mesh.cellCenters)


def wall_cells(model):
    return np.unique(model.disc.ops.id0[np.asarray(model.grid.walls)])


def centreline(model, values):
    full = model.grid.to_full(values)
    nx = model.grid.nx
    return 0.5 * (full[:, nx // 2 - 1] + full[:, nx // 2])     # x = 0 between two columns


def test_1_symmetry(paper):
    """vx antisymmetric; vy, p, J symmetric about x = 0 to 1e-8 of their maxima."""
    model, s = paper
    for values, sign in ((s.u, -1), (s.w, 1), (s.p, 1), (s.J, 1)):
        f = model.grid.to_full(values)
        assert np.nanmax(np.abs(f - sign * f[:, ::-1])) <= 1e-8 * np.nanmax(np.abs(f))


def test_3_pressure(paper):
    """Constant across high sections (spread at y = 0.9 under 2 % of max p);
    rising downward along the centreline from y = 0.95 to the funnel entrance;
    funnel maximum at least 2x the centreline value at the funnel entrance
    y = H1; the maximum lies next to a slanted wall (outer half of the
    section); the outlet row averages under 20 % of max p (p = 0 on the outlet)."""
    model, s = paper
    x, y = cells(model)
    pmax = s.p.max()
    row = np.isclose(y, model.grid.y[np.argmin(np.abs(model.grid.y - 0.9))])
    assert np.ptp(s.p[row]) < 0.02 * pmax
    c = centreline(model, s.p)
    ys = model.grid.y
    upper = (ys > 0.35) & (ys < 0.95)
    assert np.all(np.diff(c[upper]) < 0)               # increases downward
    k = int(np.argmax(s.p))
    assert y[k] < model.scene.H - model.scene.H1
    assert abs(x[k]) > 0.5 * model.scene.geometry.half_width(y[k])
    entrance = c[np.argmin(np.abs(ys - model.scene.H1))]
    assert pmax > 2 * entrance
    outlet = model.disc.ops.id0[np.asarray(model.grid.outlet)]
    assert s.p[outlet].mean() < 0.2 * pmax


def test_4_microinertia(paper):
    """J > 0.95 J0 over at least 90 % of the top row; J near 1 at the walls:
    median wall-cell J below 1.1 in the funnel and below 1.5 in the channel
    below y = 0.6 (material entering at the top is still fresh near the wall);
    the outlet centre keeps an intermediate J, 1.05 < J < J0 - 1."""
    model, s = paper
    x, y = cells(model)
    J0 = model.scene.J0
    top = np.abs(y - y.max()) < 1e-12
    assert np.mean(s.J[top] > 0.95 * J0) >= 0.9
    w = wall_cells(model)
    assert np.median(s.J[w[y[w] < 0.3]]) < 1.1
    assert np.median(s.J[w[(y[w] > 0.3) & (y[w] < 0.6)]]) < 1.5
    outlet_centre = centreline(model, s.J)[0]
    assert 1.05 < outlet_centre < J0 - 1


def test_5_velocities(paper):
    """vx significant only in and near the funnel: max |vx| above y = 0.6 is
    under 20 % of the overall max |vx|.  Dead zones: the median |vy| of the
    funnel's wall cells is under 10 % of max |vy|."""
    model, s = paper
    x, y = cells(model)
    assert np.abs(s.u[y > 0.6]).max() < 0.2 * np.abs(s.u).max()
    w = wall_cells(model)
    funnel_wall = w[y[w] < 0.3]
    assert np.median(np.abs(s.w[funnel_wall])) < 0.1 * np.abs(s.w).max()


def test_6_variable_viscosity_is_slower_and_grinds_more(paper, constant_eta0):
    """Against eta = eta0 everywhere: lower outflow, lower centreline |vy| at
    every height, lower J in every outlet cell, lower mean J."""
    mv, sv = paper
    mc, sc = constant_eta0
    qv = mv.disc.boundary_flow_rates(sv.flux)[1]
    qc = mc.disc.boundary_flow_rates(sc.flux)[1]
    assert qv < qc
    assert np.all(np.abs(centreline(mv, sv.w)) < np.abs(centreline(mc, sc.w)))
    outlet = mv.disc.ops.id0[np.asarray(mv.grid.outlet)]
    assert np.all(sv.J[outlet] < sc.J[outlet])
    assert sv.J.mean() < sc.J.mean()


def test_7_lambda_effect_under_eq_2_8():
    """MODEL.md item 7 says larger lam lowers J at the outlet.  Under eq. 2.8
    as specified, a larger lam makes eta decay faster with J, so the medium is
    *less* viscous for J > 1, flows faster, spends less time under pressure and
    keeps a *higher* J.  We measure that (the statement fails with these
    defaults; see the README, "Where we differ from the paper") and pin the
    direction here."""
    outlet_J = []
    for lam in (0.05, 0.125, 0.2):
        model, s = solve(lam=lam)
        outlet = model.disc.ops.id0[np.asarray(model.grid.outlet)]
        outlet_J.append(s.J[outlet].mean())
    assert outlet_J[0] < outlet_J[1] < outlet_J[2]
