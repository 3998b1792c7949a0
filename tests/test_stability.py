"""Stiff and extreme scenes converge with sound fields or stop with a named reason.

The full table is ``studies/stability_extremes.py``; these are its cheap cases
at n = 20.
"""

import math

import numpy as np
import pytest

import fipymodel as fm


def check_sound(ds, low=1.0):
    """No NaN, mass balance to 1e-6, low <= J <= J0 (compression-only), and for a steady
    solve no J projected onto its bounds in the last step."""
    last = ds.isel(time=-1) if "time" in ds.dims else ds
    inside = last["mask"].values == 1
    for name in ("vx", "vy", "p", "J"):
        assert np.all(np.isfinite(last[name].values[inside])), name
    assert ds.attrs["converged"] == 1
    if "time" not in ds.dims:
        assert ds.attrs["projected_cells_last_iteration"] == 0
    if ds.attrs["inflow_rate"] > 0:
        assert ds.attrs["mass_balance_error"] < 1e-6
    J = last["J"].values[inside]
    assert J.min() >= low - 1e-9 and J.max() <= ds.attrs["J0"] + 1e-9


@pytest.mark.parametrize("alpha", [1e3, 1e5])
def test_stiff_sink_steady(alpha):
    check_sound(fm.solve(fm.scene("paper", n=20, alpha=alpha)))


def test_stiff_sink_with_large_time_step():
    ds = fm.solve(fm.scene("paper-startup", n=20, alpha=1e5, dt=1.0, adaptive_dt=False,
                           t_end=3.0, snapshots=()))
    check_sound(ds, low=0.0)                 # the empty crusher starts at J = 0
    assert ds.attrs["steps"] == 3


def test_no_driving_force_with_grinding_gives_rest_and_fresh_grains():
    ds = fm.solve(fm.scene("paper", n=20, g=0.0, p0=0.0))
    inside = ds["mask"].values == 1
    assert np.abs(ds["vy"].values[inside]).max() < 1e-14
    assert np.allclose(ds["J"].values[inside], 20.0)


def test_contrast_1e6_converges_at_the_jammed_flow_rate():
    """eta*/eta0 = 1e6, lam = 2 at n = 20: converges (measured: 21 Newton iterations, 13
    of them damped, 9 with the block GMRES failed and a Picard J step instead; with
    every correction solved to 1e-10: 31, 21, 19; before that code: 35, 24, 15).  The
    flow is so slow that the grains are ground in the first cell row (residence time
    h/|vy| ~ 1e4 against 1/(alpha p) ~ 10): J <= 1.04, so eta lies within 8 % of eta*
    and the flow rate within 8 % of the Newtonian funnel's at eta = eta* (Stokes:
    Q ~ 1/eta).  Measured Q eta* / Q_N = 0.972; it is below 1 only with the transpose
    term (1.0006 without it), which an 8 % viscosity jump across the inlet row feeds."""
    ds = fm.solve(fm.scene("paper", n=20, eta_star=1e4, lam=2.0))
    check_sound(ds)
    assert ds.attrs["iterations"] <= 45                       # measured 21 (31 exact)
    assert ds.attrs["gmres_fallbacks"] > 0 and ds.attrs["damped_steps"] > 0
    assert ds.attrs["max_J"] < 1.05
    newtonian = fm.solve(fm.scene("funnel-newtonian", n=20, eta0=1e4))
    ratio = ds.attrs["outflow_rate"] / newtonian.attrs["outflow_rate"]
    assert 0.95 < ratio < 1 / 0.92


def test_low_viscosity_converges_to_a_grid_consistent_laminar_state():
    """eta0 = 1e-3 at n = 20 and 30: converges in 10 Newton iterations, no projection or
    fallback needed at n = 20; the outflow agrees between the grids to 0.3 % (measured
    0.2742 and 0.2750); we allow 2 %, far below what a spurious (non-laminar) iterate
    would give."""
    rates = []
    for n in (20, 30):
        ds = fm.solve(fm.scene("paper", n=n, eta0=1e-3))
        check_sound(ds)
        assert ds.attrs["iterations"] <= 15                    # measured 10
        rates.append(ds.attrs["outflow_rate"])
    assert abs(rates[1] - rates[0]) < 0.02 * rates[1]


@pytest.mark.parametrize("name, value", [("eta0", math.nan), ("g", math.inf), ("alpha", -1.0),
                                         ("J0", 0.5)])
def test_non_finite_or_out_of_range_parameters_are_rejected(name, value):
    with pytest.raises(fm.ParameterError, match=name):
        fm.scene("paper", **{name: value})


def test_a_coarse_level_that_fails_is_skipped_and_recorded(monkeypatch):
    """A first guess is only a help: a grid-sequencing level that stops (as the
    n = 20 level of eta*/eta0 = 1e3, lam = 2 does at 200 iterations) must not
    stop the solve on the requested grid, which then starts from rest."""
    import fipymodel.solvers.steady as solve_module
    real = solve_module.solve_newton

    def failing_on_coarse_levels(model, *args, **kwargs):
        if model.scene.n != 50:
            raise fm.SolverNotConvergedError("max-iterations", 200, {"momentum": 1.0}, "test")
        return real(model, *args, **kwargs)

    monkeypatch.setattr(solve_module, "solve_newton", failing_on_coarse_levels)
    ds = fm.solve(fm.scene("funnel-newtonian", n=50))
    assert ds.attrs["converged"] == 1 and ds.attrs["coarse_failures"] == 1
    assert "coarse_levels" not in ds.attrs
    reference = fm.solve(fm.scene("funnel-newtonian", n=50, grid_sequencing=False))
    assert np.abs(ds["vy"] - reference["vy"]).max() <= 1e-8 * np.abs(reference["vy"]).max()


def test_projected_cells_that_meet_their_equations_do_not_veto():
    """paper-thermal at n = 100 from its n = 50 answer, tolerance 1e-3: the first
    iteration meets the tolerances with 6 cells of J projected onto their bounds,
    each meeting its own cell's equation to 1.5e-8 (measured): converged in one
    iteration, veto or not.  When a projected cell is off its equation (here by
    decree: settled_where_projected answers False), the veto asks for a second
    iteration, and only a coarse level (veto_projected=False) stops at the first."""
    from fipymodel.solvers.convergence import Tolerances
    from fipymodel.solvers.newton import solve_newton
    from fipymodel.solvers.newton_system import NewtonSystem
    from fipymodel.solvers.sequencing import interpolate_state
    import fipymodel.solvers.steady as steady_module
    tolerances = Tolerances().at_least(steady_module.COARSE_TOLERANCE)
    coarse = fm.Model(fm.scene("paper-thermal", n=50))
    fine = fm.Model(fm.scene("paper-thermal", n=100))
    guess, _ = solve_newton(coarse, tolerances=tolerances)
    guess = interpolate_state(coarse, guess, fine)
    _, settled = solve_newton(fine, guess.copy(), tolerances=tolerances)
    assert settled.reason == "converged" and settled.iterations == 1
    assert settled.counters.projected_cells_last_iteration > 0
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(NewtonSystem, "settled_where_projected", lambda *args: False)
        _, first = solve_newton(fine, guess.copy(), tolerances=tolerances,
                                veto_projected=False)
        _, vetoed = solve_newton(fine, guess.copy(), tolerances=tolerances)
    assert first.reason == "converged" and first.iterations == 1
    assert vetoed.reason == "converged" and vetoed.iterations == 2
    assert vetoed.counters.projected_cells_last_iteration == 0


def test_a_projected_cell_is_settled_when_it_meets_its_own_equation():
    """settled_where_projected on paper n = 10, its solved state with J scaled by
    0.5 ... 1 across the cells: cell k's relative residual q_k = |r_k| / s_k.  A
    tolerance 1 % above q_k settles it, 1 % below does not; a field without cell
    residuals (vx) is never settled; no projected cell is settled."""
    from fipymodel.balances.base import StepContext
    from fipymodel.solvers.newton import solve_newton
    from fipymodel.solvers.newton_system import assemble
    model = fm.Model(fm.scene("paper", n=10))
    state, _ = solve_newton(model)
    state["J"] = state["J"] * np.linspace(0.5, 1.0, state["J"].size)
    system = assemble(model, state, StepContext())
    equation, r, terms = system.linearizations[1].cell_residuals["J"]
    assert equation == "microinertia" and r.shape == terms.shape == state["J"].shape
    ratio = np.abs(r) / terms
    k = int(np.argmax(ratio))
    assert ratio[k] > 0
    cells = np.zeros(r.size, dtype=bool)
    cells[k] = True
    assert system.settled_where_projected({"J": cells}, {equation: 1.01 * ratio[k]})
    assert not system.settled_where_projected({"J": cells}, {equation: 0.99 * ratio[k]})
    assert not system.settled_where_projected({"vx": cells}, {equation: 1.0})
    assert system.settled_where_projected({}, {equation: 0.0})


def test_only_the_coarse_levels_skip_the_projection_veto(monkeypatch):
    import fipymodel.solvers.steady as steady_module
    real, calls = steady_module.solve_newton, []

    def recording(model, *args, **kwargs):
        calls.append((model.scene.n, kwargs.get("veto_projected", True)))
        return real(model, *args, **kwargs)

    monkeypatch.setattr(steady_module, "solve_newton", recording)
    fm.solve(fm.scene("funnel-newtonian", n=50))
    assert len(calls) > 1 and calls[-1] == (50, True)
    assert all(n < 50 and not veto for n, veto in calls[:-1])


@pytest.mark.parametrize("overshoot, tolerated, cut", [
    (1e-4, 0.0, True),                   # a steady solve: any overshoot cuts
    (1e-4, "step", False),               # a time step: 1e-4 of the change is projected
    (2e-3, "step", True),                # ... 2e-3 of it is not
    (0.0, 0.0, False)])                  # in range: the coupled step is taken
def test_a_coupled_step_is_cut_by_an_overshoot_above_the_tolerated_fraction(
        overshoot, tolerated, cut):
    """within_bounds on paper n = 10 filled (J = J0 = 20): a J correction of
    largest change 1 (down, in cell 0) that moves cell 1 above J0 by ``overshoot``
    (times that change).  A cut correction keeps the flow's unknowns only."""
    from fipymodel.solvers.newton import STEP_OVERSHOOT, within_bounds
    model = fm.Model(fm.scene("paper", n=10))
    state = model.initial_state("filled")
    step = np.zeros_like(state["J"])
    step[0], step[1] = -1.0, overshoot
    correction = {"vx": np.zeros_like(state["vx"]), "vy": np.zeros_like(state["vy"]),
                  "p": np.zeros_like(state["p"]), "J": step}
    taken, was_cut = within_bounds(model, state, correction,
                                   STEP_OVERSHOOT if tolerated == "step" else tolerated)
    assert was_cut == cut and ("J" not in taken) == cut
    assert set(taken) - {"J"} == {"vx", "vy", "p"}
