"""The energy balance (docs/model.md section 10) against the exact channel solutions.

Measured (relative L2 error of T, channel-thermal, beta = 0): 4.1e-2, 1.05e-2,
2.6e-3, 6.6e-4 at n = 10, 20, 40, 80 (order 2.0).  With beta > 0 the
centreline T at n = 40 is 0.08 % (Lambda = 0.5 Lambda_c) and 0.9 % (0.9
Lambda_c) below the lower branch of u'' = -Lambda xi^2 exp(u), u(+-1) = 0,
whose fold is at Lambda_c = 5.6478 (u(0) = 1.2844), found here by shooting.
"""

import functools

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, minimize_scalar

import fipymodel as fm
from conftest import observed_order
from fipymodel.balances.base import FLUX, StepContext

L, S = 0.5, 0.907                 # channel half-width, S = g + p0/H of channel-thermal


def rel(a, b):
    return float(np.sqrt(np.nansum((a - b) ** 2) / np.nansum(b ** 2)))


def exact_T(ds, sc):
    """T = Pe Ec S^2 (L^4 - x^4) / (12 eta) (beta = 0, fully developed)."""
    x, _ = np.meshgrid(ds.x, ds.y)
    T = sc.Pe * sc.Ec * S ** 2 * (L ** 4 - x ** 4) / (12 * sc.eta0)
    return np.where(ds["mask"].values == 1, T, np.nan)


def T_error(n, **changes):
    sc = fm.scene("channel-thermal", n=n, **changes)
    ds = fm.solve(sc)
    assert ds.attrs["converged"] == 1
    return rel(ds["T"].values, exact_T(ds, sc))


def test_channel_temperature_is_second_order():
    ns = (10, 20, 40, 80)
    errors = [T_error(n) for n in ns]
    assert errors[2] < 5e-3                                # n = 40: 0.5 %
    assert observed_order(ns, errors) >= 1.8


# -- beta > 0: the fold of u'' = -Lambda xi^2 exp(u) ---------------------------------

def _shoot(a: float, lam: float) -> float:
    """u(1) of u'' = -lam xi^2 exp(u), u(0) = a, u'(0) = 0 (the symmetric half)."""
    sol = solve_ivp(lambda x, y: [y[1], -lam * x ** 2 * np.exp(y[0])], (0.0, 1.0), [a, 0.0],
                    rtol=1e-12, atol=1e-14)
    return float(sol.y[0, -1])


def _lam_of(a: float) -> float:
    """The Lambda for which the solution through u(0) = a meets u(1) = 0."""
    return brentq(lambda lam: _shoot(a, lam), 1e-9, 1e3)


@functools.lru_cache(maxsize=1)
def fold() -> tuple[float, float]:
    """(Lambda_c, u(0) at the fold): the largest Lambda of any solution."""
    best = minimize_scalar(lambda a: -_lam_of(a), bounds=(0.1, 5.0), method="bounded",
                           options={"xatol": 1e-10})
    return _lam_of(best.x), float(best.x)


def lower_branch_centre(lam: float) -> float:
    """u(0) on the lower branch (the one through u = 0 at Lambda = 0)."""
    return brentq(lambda a: _lam_of(a) - lam, 1e-6, fold()[1])


def test_the_one_dimensional_fold():
    """Lambda_c = 5.6478 for the channel's weight xi^2 (Bratu's, weight 1, is 0.878)."""
    lam_c, a_c = fold()
    assert lam_c == pytest.approx(5.6478, abs=1e-3) and a_c == pytest.approx(1.284, abs=1e-2)


def channel_Ec(lam: float, Pe: float = 100.0, beta: float = 1.0, eta0: float = 1.0) -> float:
    """Ec of Lambda = beta Pe Ec S^2 L^4 / eta0."""
    return lam * eta0 / (beta * Pe * S ** 2 * L ** 4)


@pytest.mark.parametrize("fraction, tolerance", [(0.5, 1e-2), (0.9, 1e-2)])
def test_thermal_thinning_follows_the_lower_branch(fraction, tolerance):
    """n = 40; measured -0.08 % and -0.9 % (near the fold dT/dLambda is large, so
    the discretisation error is amplified)."""
    lam = fraction * fold()[0]
    ds = fm.solve(fm.scene("channel-thermal", n=40, beta=1.0, Ec=channel_Ec(lam)))
    assert ds.attrs["converged"] == 1
    centre = float(np.nanmean(ds["T"].values[:, 19:21]))      # the cells at x = -+h/2
    assert centre == pytest.approx(lower_branch_centre(lam), rel=tolerance)
    # and beta T thins the medium: eta = eta0 exp(-beta T)
    np.testing.assert_allclose(ds["eta"].values, np.exp(-ds["T"].values), rtol=1e-12)


# -- the model's words, fields and input checks -----------------------------------------

def test_energy_is_left_out_unless_asked_for_and_described_when_on():
    off = fm.Model(fm.scene("channel", n=10)).describe()
    assert "energy balance: energy = false (no temperature)" in off["left out"]
    on = fm.Model(fm.scene("channel-thermal", n=10)).describe()
    assert on["equations"]["energy"] == [
        "UpwindConvectionTerm: v . grad T (Rhie-Chow fluxes)",
        "DiffusionTerm: (1/Pe) lap T, Pe = 100", "source: Ec Phi, Ec = 1, Phi = 2 eta D:D"]
    assert "temperature in the viscosity: beta = 0 (T does not act on the flow)" in on["left out"]
    assert "inlet: zero normal gradient of T (fully developed inflow)" in on["boundary conditions"]
    adiabatic = fm.Model(fm.scene("channel-thermal", n=10, thermal_walls="adiabatic"))
    assert "walls: no heat flux (adiabatic)" in adiabatic.describe()["boundary conditions"]


def test_temperature_and_dissipation_are_in_the_result():
    """Phi = eta vy'^2 = S^2 x^2 / eta in the channel, so int Phi dV = 2 S^2 L^3 / 3 per
    unit height (0.1371): the cell values integrate to it within the O(h^2) error."""
    ds = fm.solve(fm.scene("channel-thermal", n=20))
    assert ds["T"].attrs["long_name"] == "temperature rise"
    assert ds["Phi"].attrs["long_name"] == "dissipation per unit volume"
    assert ds.attrs["dissipated_power"] == pytest.approx(2 * S ** 2 * L ** 3 / 3, rel=5e-3)
    # max T against the exact fully developed profile at the centre cells x = +-h/2,
    # T = Pe Ec S^2 (L^4 - x^4) / (12 eta) (not the field's own maximum: that would
    # hold by construction); measured 2.0 % high at n = 10 and 0.50 % at n = 20
    # (order 2): 1e-2 leaves a margin of 2
    a, h = ds.attrs, float(ds.x.values[1] - ds.x.values[0])
    T_centre = a["Pe"] * a["Ec"] * S ** 2 * (L ** 4 - (h / 2) ** 4) / (12 * a["eta0"])
    assert ds.attrs["max_T"] == pytest.approx(T_centre, rel=1e-2)
    # fully developed: the outflow carries the flux-weighted profile
    x = ds.x.values
    vy = -S * (L ** 2 - x ** 2) / 2
    T = ds["T"].values[0]
    assert ds.attrs["outlet_mean_T"] == pytest.approx(np.sum(vy * T) / np.sum(vy), rel=1e-2)


def test_a_law_of_T_is_used_as_written():
    """beta would multiply a law of J by exp(-beta T); a law that names T is not touched."""
    ds = fm.solve(fm.scene("channel-thermal", n=10, viscosity="eta0*exp(-T/2)", beta=5.0,
                           Ec=2.0))
    np.testing.assert_allclose(ds["eta"].values, np.exp(-ds["T"].values / 2), rtol=1e-12)


@pytest.mark.parametrize("changes, words", [
    (dict(Pe=0.0), "Pe=0.0 is out of range"), (dict(Ec=-1.0), "Ec=-1.0 is out of range"),
    (dict(beta=-0.5), "beta=-0.5 is out of range"),
    (dict(thermal_walls="warm"), "thermal_walls='warm'"),
])
def test_bad_energy_input_names_the_parameter(changes, words):
    with pytest.raises(fm.ParameterError, match=words):
        fm.scene("channel-thermal", n=10, **changes)


# -- every path, and the Newton blocks ---------------------------------------------------

CASE = dict(n=10, beta=1.0, Ec=channel_Ec(0.5 * 5.6478), max_iterations=20000)


@pytest.fixture(scope="module")
def coupled_case():
    return fm.solve(fm.scene("channel-thermal", tolerance=1e-12, **CASE))


def assert_same(a, b, tolerance):
    for name in ("T", "vy"):
        scale = np.nanmax(np.abs(a[name].values))
        assert np.nanmax(np.abs(b[name].values - a[name].values)) < tolerance * scale, name


def test_the_transient_reaches_the_coupled_answer(coupled_case):
    """beta = 1, Lambda = 0.5 Lambda_c, n = 10, coupled to residuals 1e-12: the
    transient from the filled channel to t = 3000 measured 3.2e-11 from it (the
    slowest mode decays over about 90 time units here: t = 300 is still 4.5e-5 away)."""
    transient = fm.solve(fm.scene("channel-thermal", transient=True, initial="filled",
                                  t_end=3000.0, dt=1.0, dt_max=1000.0, tolerance=1e-12,
                                  **CASE)).isel(time=-1)
    assert_same(coupled_case, transient, 1e-8)


@pytest.mark.slow
def test_simplec_reaches_the_coupled_answer(coupled_case):
    """SIMPLEC to residuals 1e-10 (137 sweeps, 6 s) measured 4.6e-9 from the coupled answer."""
    simplec = fm.solve(fm.scene("channel-thermal", solver="simplec", tolerance=1e-10, **CASE))
    assert_same(coupled_case, simplec, 1e-7)


def test_energy_jacobian_blocks_match_finite_differences():
    """The T rows' blocks with respect to T (through eta(J, T)), J, vx, vy, omega and
    the face fluxes against central differences (Phi is quadratic in the velocity
    and omega, eta exponential in T: differences of step 1e-6, mismatch < 1e-6)."""
    from test_spin import finite_difference_check, smooth_state
    model = fm.Model(fm.scene("channel-micropolar", n=10, energy=True, beta=0.7, Ec=3.0,
                              viscosity="eta0*(1 + J/4)", J_field=lambda x, y: 2 + x + y))
    state = smooth_state(model)
    state["T"] = 0.3 * (1 + np.cos(np.pi * np.asarray(model.grid.mesh.cellCenters[0])))
    energy = model.balance("energy")
    ctx = StepContext()
    columns = ("vx", "vy", "p", "omega", "J", "T")
    blocks = energy.linearize(state, ctx).rows(columns).blocks
    for unknown in ("T", "vx", "vy", "omega", "J", FLUX):
        if (("T", unknown)) in blocks:
            err = finite_difference_check(lambda s: energy.linearize(s, ctx), state, "T", unknown,
                                          blocks, walls=model.disc.ops.wall, columns=columns)
            assert err < 1e-6, unknown
    assert ("T", "J") in blocks and ("T", "omega") in blocks


# -- above the fold: no steady state ---------------------------------------------------

#: the fold of channel-thermal at beta = 1 and n = 20 as the 2-D solver brackets it
#: (test_above_the_fold_stops_with_no_steady_state): Ec in [1.12463, 1.12522]
FOLD_EC_N20 = 1.12463


def refusal_above_the_fold(n: int, factor: float):
    """The NoSteadyStateError of channel-thermal (beta = 1) at Lambda = factor Lambda_c,
    checked for what every refusal holds: the reason, a bracket 1e-3 wide whose low end
    is the last converged Ec, and the words; ``(error, low, high, Lambda_c)``."""
    from fipymodel.solvers.thermal_fold import NoSteadyStateError
    lam_c = fold()[0]
    with pytest.raises(NoSteadyStateError) as caught:
        fm.solve(fm.scene("channel-thermal", n=n, beta=1.0, Ec=channel_Ec(factor * lam_c)))
    err = caught.value
    assert err.reason == "no-steady-state"
    low, high = err.fold_bracket
    assert err.last_converged == low and (high - low) <= 1.1e-3 * low
    assert "thermal runaway" in str(err) and f"{low:.6g} (the last converged)" in str(err)
    return err, low, high, lam_c


@pytest.mark.slow
def test_above_the_fold_stops_with_no_steady_state():
    """Lambda = 1.1 Lambda_c: continuation in Ec from Ec = 0 brackets the fold to
    1e-3 and stops, naming it; no field is returned.  Measured at n = 20: Lambda in
    [5.7823, 5.7854], 2.4 % above the 1-D fold (n = 40: 0.66 %, second order; slow
    test below)."""
    err, low, high, lam_c = refusal_above_the_fold(20, 1.1)
    assert channel_Ec(lam_c) < low < channel_Ec(1.03 * lam_c)      # the n = 20 error: +2.4 %
    assert low == pytest.approx(FOLD_EC_N20, rel=1e-3)
    assert "channel: Lambda = beta Pe Ec S^2 L^4 / eta0" in str(err)


#: the fold of channel-thermal at beta = 1 and n = 10, measured apart from the
#: continuation: sigma_min of the Newton Jacobian on the lower branch at Ec = 1.16248
#: (1 - d), d = 0.04, 0.01, 0.0025, 0.000625, was 1.589e-4, 8.16e-5, 4.21e-5, 2.28e-5
#: (like sqrt(Ec_c - Ec)); sigma^2 extrapolated to 0 from successive pairs gives
#: Ec_c = 1.16336, 1.16273, 1.16265 (differences falling eightfold), and a
#: quadratic in Ec through the last three 1.16265: Ec_c = 1.16264 +- 2e-5, Lambda
#: = 5.9778, 5.84 % above the 1-D fold
FOLD_EC_N10 = 1.16264


def test_above_the_fold_stops_with_no_steady_state_at_n10():
    """The default run's real refusal (the n = 20 and n = 40 ones are slow): n = 10,
    Lambda = 1.3 Lambda_c (as the command-line test): 3.4-4.9 s in this file's run (2.8 s
    of CPU; alone 7.3 s with the 1-D fold's shooting, two cores shared with other
    runs).  Planted, Ec Phi at 0.9 of itself fails it.  Measured bracket Ec in [1.162476,
    1.163382] (Lambda in [5.9769, 5.9816]): it holds FOLD_EC_N10 (1.6e-4 above its
    low end, 7.4e-4 below its high end; the estimate is good to 2e-5), +5.83 % above
    the 1-D fold.  The bound on that error: at least the n = 20 one, +2.4 % (the error
    falls with n: +5.8 %, +2.4 %, +0.66 % at n = 10, 20, 40), and at most 4 x 2.4 % =
    9.6 % (< 10 %), what n = 20's error would be at n = 10 were the fold already
    second order there (it approaches order 2 from below: 1.28 over n = 10-20, 1.86
    over 20-40)."""
    _, low, high, lam_c = refusal_above_the_fold(10, 1.3)
    assert low < FOLD_EC_N10 < high
    assert channel_Ec(1.024 * lam_c) < low and high < channel_Ec(1.10 * lam_c)


@pytest.mark.slow      # 10 s
def test_the_command_line_exits_non_zero_above_the_fold_and_writes_nothing(tmp_path, capsys):
    from fipymodel.cli import main
    out = tmp_path / "hot.nc"
    code = main(["run", "channel-thermal", "--n", "10", "--set", "beta=1",
                 "--set", f"Ec={channel_Ec(1.3 * fold()[0])}", "--out", str(out), "--quiet"])
    assert code == 3 and not out.exists()
    err = capsys.readouterr().err
    assert "fipymodel: solver stopped: no-steady-state" in err and "thermal runaway" in err
    assert "(the last converged)" in err and "fold in [" in err


def test_the_jacobian_turns_singular_like_the_square_root_at_the_fold():
    """sigma_min of the Newton Jacobian on the lower branch at Ec = Ec_c (1 - d), d =
    0.16, 0.04, 0.01 (n = 20): measured 7.08e-5, 3.69e-5, 1.88e-5, halving as d
    quarters (sqrt(d)); the answers lie on the lower branch by the determinant's sign."""
    from fipymodel.solvers.thermal_fold import smallest_singular_value
    sigma = []
    for d in (0.16, 0.04, 0.01):
        model = fm.Model(fm.scene("channel-thermal", n=20, beta=1.0, Ec=FOLD_EC_N20 * (1 - d)))
        state, report = fm.solve_steady(model)
        assert report.converged and report.thermal_branch == "lower"
        sigma.append(smallest_singular_value(model, state))
    ratios = np.array(sigma[:-1]) / np.array(sigma[1:])
    assert np.all((ratios > 1.8) & (ratios < 2.2)), ratios


@pytest.mark.slow
def test_the_fold_matches_the_one_dimensional_fold_at_n40():
    """n = 40 (43 s): Lambda in [5.6853, 5.6883], 0.66 % above Lambda_c = 5.6478."""
    from fipymodel.solvers.thermal_fold import NoSteadyStateError
    lam_c = fold()[0]
    with pytest.raises(NoSteadyStateError) as caught:
        fm.solve(fm.scene("channel-thermal", n=40, beta=1.0, Ec=channel_Ec(1.1 * lam_c)))
    low, high = caught.value.fold_bracket
    assert channel_Ec(lam_c) < low and high < channel_Ec(1.01 * lam_c)


def test_an_upper_branch_answer_is_named_as_such():
    """Started near the upper branch (T 12 times the lower one, Lambda = 0.5 Lambda_c;
    8 times also lands there, 5 times falls back to the lower one), Newton converges
    there: the report says "upper" (the determinant's sign differs from that of the
    branch through Ec = 0), never a silent "converged".  Its max T tends to the 1-D
    upper branch's u(0) = 3.4426 at second order (measured 4.0085, 3.6013, 3.4833 at
    n = 10, 20, 40: +4.6 % at n = 20)."""
    from fipymodel.solvers.steady import SteadyStrategy, solve_steady
    lam = 0.5 * fold()[0]
    model = fm.Model(fm.scene("channel-thermal", n=20, beta=1.0, Ec=channel_Ec(lam)))
    lower, report = fm.solve_steady(model)
    assert report.thermal_branch == "lower"
    start = lower.copy()
    start["T"] = 12 * lower["T"]
    upper, report = solve_steady(model, SteadyStrategy(), start)
    assert report.converged and report.thermal_branch == "upper"
    a_upper = brentq(lambda a: _lam_of(a) - lam, fold()[1], 10.0)
    assert float(upper["T"].max()) == pytest.approx(a_upper, rel=0.06)


@pytest.mark.slow
def test_simplec_above_the_fold_stops_with_no_steady_state_too():
    """SIMPLEC cannot tell a fold from its own failure (here T runs away until eta
    underflows): the coupled continuation in Ec decides, so the reason is named
    (n = 10, Lambda = 1.3 Lambda_c; 13 s)."""
    from fipymodel.solvers.thermal_fold import NoSteadyStateError
    with pytest.raises(NoSteadyStateError):
        fm.solve(fm.scene("channel-thermal", n=10, beta=1.0, solver="simplec",
                          max_iterations=300, Ec=channel_Ec(1.3 * fold()[0])))


def test_the_branch_check_costs_one_factorisation_and_can_be_switched_off():
    """The branch of a heated answer from its tangent (one LU of the Newton Jacobian):
    the same "lower" as the determinant's sign against a cold solve at Ec ~ 0 (the check
    it replaces: a second Newton solve and two LUs), and thermal_branch = "off" says it
    was not checked."""
    from fipymodel.solvers.thermal_fold import (_heating, branch, determinant_sign,
                                                newton_matrix, start_heating)
    from fipymodel.solvers.newton import solve_newton
    model = fm.Model(fm.scene("paper-thermal", n=20))
    state, report = fm.solve_steady(model)
    assert report.thermal_branch == branch(model, state) == "lower"
    here = determinant_sign(newton_matrix(model, state))
    with _heating(model, start_heating(model.balance("energy").Ec)):
        cold, _ = solve_newton(model)
        assert determinant_sign(newton_matrix(model, cold)) == here
    off = fm.solve(fm.scene("paper-thermal", n=20, thermal_branch="off"))
    assert off.attrs["steady_branch"] == "not checked (thermal_branch = 'off')"
    assert off.attrs["thermal_branch"] == "off"                  # the scene's parameter
