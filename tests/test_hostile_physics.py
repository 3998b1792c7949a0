"""Hostile input on the physics side: no wrong answer called converged, every refusal named.

Case ids are those of the hostile-input report the tests come from (c07: the
stiff grinding rate; e12: the closed heated box; p35-p41, p82, c01: parameters
that do nothing in their scene; p71, p78, p79, p81: --set of fields that are
not parameters; u02: a user parameter's bad value; s43-s45: dimensional
inputs out of range; v05: a fixed-step run of 1e8 steps; m32: fm.solve of a
name).
"""

import warnings

import numpy as np
import pytest

import fipymodel as fm
from fipymodel.cli import main
from fipymodel.scenes.scene import UnusedParameterWarning
from fipymodel.solvers.acceptance import NO_STEADY_STATE, WRONG_BRANCH

PAPER_FILE = """base = "paper"
n = 10
[dimensional]
rho0 = 1500.0
G = 9.81
H = 2.0
H1 = 1.4
L = 1.0
L0 = 0.4
eta_min = 50.0
eta_max = 500.0
alpha0 = {alpha0}
"""


@pytest.fixture(autouse=True)
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)


def error_line(capsys, argv, code=2) -> str:
    assert main(argv) == code
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err


# -- wrong branches are not converged (c07, c07c) ------------------------------------------

@pytest.fixture(scope="module")
def stiff_grinding():
    """paper n = 10 with alpha = 1e8: Newton from rest converges to a branch on which the
    medium flows up through the outlet (outflow -2.52); the answer, which alpha = 10 ...
    1e3 at n = 10 and alpha = 1e8 at n = 20 give, is about +0.18."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fm.solve(fm.scene("paper", n=10, alpha=1e8))


def test_the_stiff_grinding_rate_reaches_the_downward_branch(stiff_grinding):
    ds = stiff_grinding
    assert ds.attrs["converged"]
    out = float(fm.outlet(ds)["outflow_rate"])
    # the same grid at a moderate rate (alpha = 1e3: J is ground to 1 within a few cells
    # either way, so the flow is nearly the same): 0.1771; the reversed branch: -2.52
    assert out == pytest.approx(0.177, abs=0.002)
    assert float(ds.attrs["fraction_p_negative"]) < 0.05      # reversed branch: 0.886
    assert int(ds.attrs["continuation_steps"]) > 0             # reached from rest


def test_a_reversed_branch_is_rejected_by_name():
    """The flow balance rejects a state whose outflow is negative although p0 + g H > 0."""
    model = fm.Model(fm.scene("paper", n=10))
    state = model.initial_state()
    outlet = np.asarray(model.grid.outlet, dtype=bool)
    state.flux = np.where(outlet, -0.1, 0.0)                   # 0.1 per face into the outlet
    why = model.flow.rejects(state)
    assert why is not None and "flows up through the outlet" in why and "g = 0.907" in why
    state.flux = np.where(outlet, 0.1, 0.0)
    assert model.flow.rejects(state) is None


def test_without_a_retry_the_wrong_branch_stops_with_its_reason():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(fm.SolverDivergedError) as info:
            fm.solve(fm.scene("paper", n=10, alpha=1e8, continuation=False))
    assert info.value.reason == WRONG_BRANCH
    assert "flows up through the outlet" in str(info.value)


def test_a_temperature_below_its_boundary_values_is_rejected():
    """Dissipation only heats and every prescribed T is 0: a converged T < 0 is wrong."""
    model = fm.Model(fm.scene("channel-thermal", n=10))
    state = model.initial_state()
    energy = model.balance("energy")
    state["T"] = np.full(model.disc.nc, 0.5)
    assert energy.rejects(state) is None
    state["T"][3] = -1e-3
    assert "below the boundary value 0" in energy.rejects(state)


# -- a scene without a steady state (e12) ----------------------------------------------------

def test_a_closed_heated_box_with_adiabatic_walls_has_no_steady_state(capsys):
    err = error_line(capsys, ["run", "cavity", "--n", "16", "--set", "energy=true", "--set",
                              "thermal_walls=adiabatic", "--quiet", "--out", "e11.nc"], code=3)
    assert NO_STEADY_STATE in err and "thermal_walls = 'isothermal'" in err


def test_the_closed_box_is_refused_before_any_iteration():
    with pytest.raises(fm.SolverDivergedError) as info:
        fm.solve(fm.scene("cavity", n=16, energy=True, thermal_walls="adiabatic"))
    assert info.value.reason == NO_STEADY_STATE and info.value.iteration == 0


def test_the_closed_box_with_isothermal_walls_is_heated_not_cooled():
    """The same box with T = 0 on its walls: a steady state exists, and T >= 0 in it."""
    ds = fm.solve(fm.scene("cavity", n=16, energy=True))
    T = ds["T"].values[np.isfinite(ds["T"].values)]
    assert ds.attrs["converged"] and T.min() >= -1e-9 * T.max() and T.max() > 0


# -- parameters that do nothing (p35-p41, p82, c01) -----------------------------------------

@pytest.mark.parametrize("changes, name, because", [
    ({"gamma": 1.0}, "gamma", "kappa = 0"),                       # p35
    ({"s": 1.0}, "s", "kappa = 0"),                               # p36
    ({"Pe": 1e3}, "Pe", "energy = false"),                        # p39
    ({"Ec": 5.0}, "Ec", "energy = false"),                        # p40
    ({"beta": 2.0}, "beta", "energy = false"),                    # p41
    ({"snapshots": (1.0, 2.0), "t_end": 5.0}, "snapshots", "transient = false"),   # c01
    ({"alpha": 3.0, "grinding": "none"}, "alpha", "grinding = 'none'"),
])
def test_a_parameter_without_effect_is_named(changes, name, because):
    with pytest.warns(UnusedParameterWarning, match=f"{name}=.* has no effect: {because}"):
        sc = fm.scene("paper", **changes)
    assert name in sc.unused_parameters()
    left_out = fm.Model(sc).describe()["left out"]
    assert any(line.startswith(f"parameter {name} ") for line in left_out)


def test_parameters_in_use_are_not_named():
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnusedParameterWarning)
        for name in fm.SCENES:
            assert fm.scene(name).unused_parameters() == {}
        assert fm.scene("paper", energy=True, Pe=1e3, beta=1.0).unused_parameters() == {}
        # J0 still sets the viscosity without grinding (eta(J0))
        assert fm.scene("paper", grinding="none", J0=5.0).unused_parameters() == {}


def test_the_command_line_prints_the_warning_once(capsys):
    assert main(["describe", "paper", "--n", "10", "--set", "Pe=1e3", "--set", "beta=5"]) == 0
    err = capsys.readouterr().err
    assert err.count("fipymodel: warning:") == 1 and "Traceback" not in err
    assert "Pe=1000.0 has no effect" in err and "beta=5.0 has no effect" in err


# -- fields that are not parameters (p71, p78, p79, p81) and bad user values (u02) ----------

@pytest.mark.parametrize("item, words", [
    ("J_field=1", "J_field is a Python callable"),                # p71, p78
    ("name=1", "name is not a parameter"),                        # p79
    ("dimensional=1", "[dimensional] table"),                     # p81
    ("mask=0", "mask is a Python callable"),
])
def test_set_of_a_field_that_is_not_a_parameter(item, words, capsys):
    assert words in error_line(capsys, ["describe", "paper", "--n", "10", "--set", item])


def test_a_callable_field_given_a_number_is_refused():
    with pytest.raises(fm.ParameterError, match="J_field=1.0 must be a Python callable"):
        fm.Scene(J_field=1.0)


def test_a_user_parameter_with_a_bad_value_is_named(tmp_path, capsys):        # u02, u06
    path = tmp_path / "pl.toml"
    path.write_text('base = "paper"\nn = 10\nviscosity = "eta0 * J**n_exp"\n'
                    "[parameters]\nn_exp = 0.5\n")
    for value in ("abc", ""):
        err = error_line(capsys, ["describe", str(path), "--set", f"n_exp={value}"])
        assert "must be a number" in err and "unknown parameter" not in err


def test_a_scene_named_in_the_changes_is_renamed():
    assert fm.scene("paper", name="mine").name == "mine"


# -- dimensional inputs (s43-s45) ------------------------------------------------------------

@pytest.mark.parametrize("alpha0, words", [
    ("1e200", "beyond the range of floating point"),              # s43
    ("1e-200", "beyond the range of floating point"),             # s44
    ("1", "alpha = alpha0^2 pc H^2 rho0 = 1.23606e+08"),          # s45
])
def test_dimensional_inputs_out_of_range(alpha0, words, tmp_path, capsys):
    path = tmp_path / "dim.toml"
    path.write_text(PAPER_FILE.format(alpha0=alpha0))
    err = error_line(capsys, ["describe", str(path)])
    assert words in err and "alpha0=" in err


# -- time-step counts (v05) and the API (m32) ------------------------------------------------

def test_a_fixed_step_run_of_1e8_steps_is_refused_before_it_starts(capsys):
    err = error_line(capsys, ["run", "paper", "--n", "10", "--set", "transient=true", "--set",
                              "adaptive_dt=false", "--set", "dt=1e-6", "--out", "v05.nc"])
    assert "1.05e+08 steps, above max_steps=100000" in err


def test_an_adaptive_run_stops_at_max_steps():
    with pytest.raises(fm.SolverDivergedError) as info:
        fm.solve(fm.scene("channel", n=10, transient=True, t_end=1.0, dt=1e-3, dt_max=1e-3,
                          max_steps=3))
    assert info.value.reason == "max-steps" and info.value.iteration == 3


def test_a_march_whose_pace_cannot_reach_t_end_stops_at_its_first_pace_window():
    """dt held at 1e-3 to t_end = 1: 1,000 steps against max_steps = 500.  The pace
    window is 500 / 100 -> 10 steps (PACE_MIN_WINDOW); after them 0.99 is left, 990
    steps at the pace, 490 in the budget: the march stops at step 10, not 500."""
    with pytest.raises(fm.SolverDivergedError) as info:
        fm.solve(fm.scene("channel", n=10, transient=True, t_end=1.0, dt=1e-3, dt_max=1e-3,
                          max_steps=500))
    assert info.value.reason == "max-steps" and info.value.iteration == 10
    assert "mean dt of 0.001" in str(info.value) and "needs 990 more steps" in str(info.value)
    assert "490 are left of max_steps=500" in str(info.value)


def test_a_march_within_its_budget_is_not_stopped_by_its_pace():
    """The same pace to t_end = 0.05: 50 steps, exactly max_steps = 50.  Each window
    of 10 steps leaves as many steps at the pace as the budget (40 of 40, 30 of 30,
    ...): the march is not stopped by the rounding of t_end - t."""
    ds = fm.solve(fm.scene("channel", n=10, transient=True, t_end=0.05, dt=1e-3, dt_max=1e-3,
                           max_steps=50))
    assert ds.attrs["converged"] == 1 and ds.attrs["steps"] == 50


def test_solve_takes_a_scene_name_and_refuses_other_types():
    ds = fm.solve("channel")
    assert ds.attrs["name"] == "channel" and ds.attrs["converged"]
    with pytest.raises(TypeError, match="fm.solve\\(fm.scene\\('paper'\\)\\)"):
        fm.solve(3)
    with pytest.raises(fm.ParameterError, match="unknown scene 'nosuch'"):
        fm.solve("nosuch")


# -- shapes the grid cannot hold (g13, g16), extreme groups (v02) ----------------------------

NECK = [[-0.5, 1], [0.5, 1], [0.5, 0.55], [0.02, 0.55], [0.02, 0.45], [0.5, 0.45], [0.5, 0.3],
        [0.2, 0], [-0.2, 0], [-0.5, 0.3], [-0.5, 0.45], [-0.02, 0.45], [-0.02, 0.55],
        [-0.5, 0.55]]


def test_a_neck_narrower_than_a_cell_is_refused_with_the_parts():              # g13
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(fm.GeometryError, match="falls into 2 parts") as info:
            fm.Model(fm.scene("paper", n=20, shape=NECK))
    # the neck is 0.04 wide, a cell 0.05: the parts end at the neck, y = 0.45 and 0.55
    assert "y = [0, 0.45]" in str(info.value) and "y = [0.55, 1]" in str(info.value)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert fm.Model(fm.scene("paper", n=100, shape=NECK)).grid.number_of_cells > 0


def test_collinear_vertices_are_a_simple_polygon():                             # g16
    """The paper funnel with its slanted walls split into 100 collinear pieces each (rounded
    to 6 digits) is the funnel: the same cells at n = 20."""
    right = [(round(0.5 - 0.3 * k / 100, 6), round(0.3 - 0.3 * k / 100, 6)) for k in range(101)]
    left = [(-x, y) for x, y in reversed(right)]
    shape = [(-0.5, 1.0), (0.5, 1.0)] + right + left
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        split = fm.Model(fm.scene("paper", n=20, shape=shape)).grid.mask
    assert np.array_equal(split, fm.Model(fm.scene("paper", n=20)).grid.mask)


def test_touching_edges_are_still_refused():
    with pytest.raises(fm.GeometryError, match="cross or touch"):
        fm.scene("paper", shape=[[-0.5, 1], [0.5, 1], [0.5, 0], [0.1, 0], [0.5, 0.5],
                                 [-0.5, 0.5], [-0.1, 0], [-0.5, 0]])


def test_a_peclet_number_whose_conduction_overflows_is_refused():                # v02
    with pytest.raises(fm.ParameterError, match="Pe=1e-308 is out of range"):
        fm.scene("paper-thermal", Pe=1e-308)


# -- an interrupt says what was kept -----------------------------------------------------------

def test_an_interrupted_transient_prints_the_command_that_resumes(monkeypatch, capsys):
    import fipymodel.runner

    def killed(scene, *, out, **kwargs):
        out.path.write_bytes(b"partial")          # as after a snapshot
        raise KeyboardInterrupt
    monkeypatch.setattr(fipymodel.runner, "solve", killed)
    argv = ["run", "paper-startup", "--n", "10", "--quiet", "--out", "ps.nc"]
    assert main(argv) == 130
    err = capsys.readouterr().err
    assert "ps.nc keeps the snapshots done so far" in err
    assert err.strip().endswith("fipymodel run paper-startup --n 10 --quiet --out ps.nc --resume")


def test_an_interrupted_steady_solve_says_nothing_was_written(monkeypatch, capsys):
    import fipymodel.runner

    def killed(scene, **kwargs):
        raise KeyboardInterrupt
    monkeypatch.setattr(fipymodel.runner, "solve", killed)
    assert main(["run", "channel", "--n", "10", "--quiet"]) == 130
    assert "nothing was written" in capsys.readouterr().err


def test_the_api_keeps_a_partial_transient_too(tmp_path):
    ds = fm.solve(fm.scene("channel", n=10, transient=True, t_end=0.1, snapshots=(0.05, 0.1)))
    ds.attrs.update(complete=0, snapshots_done=1)
    ds.to_netcdf(tmp_path / "part.nc")
    with pytest.raises(fm.ParameterError, match="holds a partial transient"):
        fm.solve(fm.scene("channel", n=10), out=tmp_path / "part.nc")


def test_a_spin_layer_thinner_than_a_cell_is_named():                            # e02
    from fipymodel.geometry.gridcheck import ResolutionWarning
    with pytest.warns(ResolutionWarning, match="sqrt\\(gamma/kappa\\) = 1e-06 is below half a "
                                               "cell \\(h = 0.1\\).*n >= 500000"):
        fm.Model(fm.scene("paper", n=10, kappa=0.01, gamma=1e-14))
    with warnings.catch_warnings():
        warnings.simplefilter("error", ResolutionWarning)
        fm.Model(fm.scene("paper-micropolar", n=20))      # 0.03 against h / 2 = 0.025
