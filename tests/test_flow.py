"""Steady flow: Hagen-Poiseuille, conservation, symmetry, solver-path independence."""

import numpy as np
import pytest

import fipymodel as fm
from conftest import observed_order
from fipymodel.verification.exact import poiseuille_vy


def solve_state(scene):
    model = fm.Model(scene)
    state, info = fm.solve_steady(model)
    assert info.reason == "converged"
    return model, state, info


def poiseuille_error(n, p0=0.0, inertia=False, solver="coupled"):
    sc = fm.scene("channel", n=n, p0=p0, inertia=inertia, solver=solver, eta0=0.5,
                  max_iterations=20000)
    model, state, _ = solve_state(sc)
    x = np.asarray(model.grid.mesh.cellCenters[0])
    exact = poiseuille_vy(x, p0=p0, g=sc.g, eta=sc.eta0)
    return np.linalg.norm(state["vy"] - exact) / np.linalg.norm(exact), model, state


def test_poiseuille_within_one_percent_on_20_cells():
    err, _, state = poiseuille_error(20)
    assert err < 0.01
    assert np.max(np.abs(state["vx"])) < 1e-10 * np.max(np.abs(state["vy"]))


def test_poiseuille_second_order():
    ns = [10, 20, 40]
    errors = [poiseuille_error(n)[0] for n in ns]
    assert observed_order(ns, errors) >= 1.8


@pytest.mark.parametrize("inertia", [False, True])
def test_poiseuille_with_inlet_pressure_follows_total_gradient(inertia):
    err, model, state = poiseuille_error(20, p0=0.8, inertia=inertia)
    assert err < 0.01
    y = np.asarray(model.grid.mesh.cellCenters[1])
    assert np.allclose(state["p"], 0.8 * y, atol=1e-8)      # linear pressure


def test_simple_path_gives_the_poiseuille_answer():
    err_c, _, s_c = poiseuille_error(10)
    err_s, _, s_s = poiseuille_error(10, solver="simplec")
    assert abs(err_c - err_s) < 1e-6
    assert np.allclose(s_c["vy"], s_s["vy"], rtol=0, atol=1e-6 * np.abs(s_c["vy"]).max())


@pytest.fixture(scope="module")
def funnel():
    return solve_state(fm.scene("funnel-newtonian", n=40, eta0=0.1, inertia=True))


def test_funnel_mass_conservation(funnel):
    model, state, _ = funnel
    inflow, outflow = model.disc.boundary_flow_rates(state.flux)
    assert inflow > 0
    assert abs(inflow - outflow) / inflow < 1e-6


def test_funnel_symmetry(funnel):
    model, state, _ = funnel
    grid = model.grid
    for values, sign in ((state["vx"], -1), (state["vy"], 1), (state["p"], 1)):
        f = grid.to_full(values)
        mirrored = sign * f[:, ::-1]
        scale = np.nanmax(np.abs(f))
        assert np.nanmax(np.abs(f - mirrored)) <= 1e-8 * scale


def test_funnel_pressure_follows_the_share_of_the_weight_the_walls_do_not_carry(funnel):
    """Slice balance of the y-momentum across the straight channel (half-width L) where
    the flow is developed (v independent of y, so no momentum-flux change, inertia or
    not): the wall shear of a profile carrying the flow rate Q balances the fraction
    Q / Q_P of the weight, Q_P = 2 g L^3 / (3 eta) the Poiseuille rate of a channel
    without funnel (where p = 0), and the slice-averaged pressure gradient the rest:

        <p>(y) = g (1 - Q / Q_P) (H - y).

    The funnel holds the flow back (0 < Q < Q_P), so the medium pushes on the walls.
    Measured at n = 40: within 0.3 % for y >= 0.7 (more than one half-width above the
    funnel at y = 0.3, the flow develops over about a width), 0.7 % at y = 0.5, 4 % at
    y = 0.3; we test y in [0.6, 0.95] to 2 %."""
    model, state, _ = funnel
    sc = model.scene
    _, outflow = model.disc.boundary_flow_rates(state.flux)
    q_poiseuille = 2 * sc.g * sc.L ** 3 / (3 * sc.eta0)
    assert 0.1 < outflow / q_poiseuille < 0.5                  # measured 0.26
    x, y = (np.asarray(c) for c in model.grid.mesh.cellCenters)
    rows = np.unique(np.round(y, 9))
    rows = rows[(rows >= 0.6) & (rows <= 0.95)]
    average = np.array([state["p"][np.isclose(y, r)].mean() for r in rows])
    developed = sc.g * (1 - outflow / q_poiseuille) * (sc.H - rows)
    assert np.abs(average / developed - 1).max() < 0.02
    outlet_cells = model.disc.ops.id0[np.asarray(model.grid.outlet)]
    assert np.abs(state["p"][outlet_cells]).max() < state["p"].max()


def test_simplec_and_coupled_converge_to_the_same_fields():
    """Relaxation-independent Rhie-Chow: the answer does not depend on the path.

    At a relative tolerance of 1e-10 the iterates agree to about 1e-9 at n = 10
    (measured 6.3e-10 SIMPLEC, 2.9e-9 SIMPLE; 1.2e-8 at n = 20, where the same
    check takes four times as long); a face flux whose Rhie-Chow term depends on
    the relaxation factor moves the answer by far more than the 1e-6 allowed.
    """
    sc = fm.scene("funnel-newtonian", n=10, eta0=0.2, inertia=True, tolerance=1e-10)
    _, s_c, _ = solve_state(sc)
    answers = []
    for solver, ru, rp in (("simplec", 0.8, 1.0), ("simple", 0.7, 0.3)):
        _, s, info = solve_state(sc.replace(solver=solver, relax_velocity=ru, relax_pressure=rp,
                                            max_iterations=20000))
        answers.append(s)
    for s in answers:
        for a, b in ((s_c["vx"], s["vx"]), (s_c["vy"], s["vy"]), (s_c["p"], s["p"])):
            assert np.abs(a - b).max() <= 1e-6 * np.abs(a).max()


def test_no_driving_force_gives_rest():
    sc = fm.scene("funnel-newtonian", n=20, g=0.0, p0=0.0)
    model, state, info = solve_state(sc)
    assert np.all(np.isfinite(state["vy"])) and np.abs(state["vy"]).max() < 1e-14
    assert np.abs(state["p"]).max() < 1e-14


def cavity_extremes(n):
    ds = fm.solve(fm.scene("cavity", n=n))
    assert ds.attrs["converged"] == 1
    nx = ds.sizes["x"]
    u = 0.5 * (ds["vx"].values[:, nx // 2 - 1] + ds["vx"].values[:, nx // 2])   # x = 0
    v = 0.5 * (ds["vy"].values[nx // 2 - 1, :] + ds["vy"].values[nx // 2, :])   # y = 0.5
    return u.min(), v.max(), v.min()


def test_lid_driven_cavity_against_ghia_re100():
    """Ghia, Ghia & Shin (1982), Re = 100: min u on the vertical centreline
    -0.21090, extremes of v on the horizontal centreline 0.17527 and -0.24533.
    Upwind convection is first order: we ask for 6 % / 3 % at n = 64 and for
    the u error to shrink by at least 1.6x from n = 32 to 64."""
    ghia = np.array([-0.21090, 0.17527, -0.24533])
    e32 = np.abs(np.array(cavity_extremes(32)) - ghia) / np.abs(ghia)
    e64 = np.abs(np.array(cavity_extremes(64)) - ghia) / np.abs(ghia)
    assert e64[0] < 0.06 and e64[1] < 0.03 and e64[2] < 0.03
    assert e64[0] < e32[0] / 1.6
