"""A compressible medium: the incompressible limit at O(1/K), the mass balance, the slender
channel's lubrication law (an ODE solved here with scipy), compaction, results and refusals."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

import fipymodel as fm


@pytest.fixture(scope="module")
def incompressible():
    return fm.solve(fm.scene("paper", n=20), progress=False)


def test_a_stiff_medium_is_the_incompressible_one_at_order_one_over_k(incompressible):
    """delta = 0, K = 1e2, 1e3, 1e4: the outflow and vy differ from the incompressible
    answer as 1/K (measured outflow 3.90e-3, 3.85e-4, 3.84e-5 relative; vy 1.67e-3,
    1.65e-4, 1.65e-5), with the incompressible model's Newton iterations."""
    q0 = float(fm.outlet(incompressible)["outflow_rate"])
    changes = []
    for K in (1e2, 1e3, 1e4):
        ds = fm.solve(fm.scene("paper", n=20, compressible=True, K=K, delta=0.0),
                      progress=False)
        assert ds.attrs["iterations"] == incompressible.attrs["iterations"]
        changes.append((abs(float(fm.outlet(ds)["outflow_rate"]) / q0 - 1),
                        np.nanmax(np.abs(ds["vy"].values - incompressible["vy"].values))))
    for k in (0, 1):
        slope = np.polyfit(np.log([1e2, 1e3, 1e4]), np.log([c[k] for c in changes]), 1)[0]
        assert -1.05 < slope < -0.95
    assert changes[-1][0] < 5e-5


@pytest.fixture(scope="module")
def compacting():
    """paper, K = 2, delta = 0.3, n = 20.  This strongly compacting crusher has (at least)
    two steady states on coarse grids: grid-sequenced Newton reaches a slow one with the
    central face density (mass outflow 0.483, compaction 1.48, outlet J 5.69) and a fast
    one with the upwind density (3.97, 2.39, 13.6); n = 40 gives the fast one with both
    (4.09, 2.07 / 2.24); at n = 80 cold Newton diverges for both and the pseudo-transient
    start reaches the slow one (0.499, 1.55 / 1.56)."""
    return fm.solve(fm.scene("paper", n=20, compressible=True, K=2.0, delta=0.3),
                    progress=False)


def test_the_mass_flow_in_is_the_mass_flow_out(compacting):
    """Measured: 9.8e-8 of the mass flow (the Newton tolerance 1e-8 on the scale-free
    continuity residual); the volume flows differ by the compaction."""
    ds = compacting
    assert ds.attrs["converged"] == 1
    assert float(fm.balance(ds)["mass_balance_error"]) < 5e-7
    assert ds.attrs["mass_inflow_rate"] == pytest.approx(ds.attrs["mass_outflow_rate"], rel=5e-7)
    volume_in = float(ds["inlet_flux"].sum())
    # compacted 1.48 times: the volume flows differ by the densities' ratio
    assert ds.attrs["compaction"] > 1.3
    assert float(fm.outlet(ds)["outflow_rate"]) == pytest.approx(
        volume_in / ds.attrs["compaction"], rel=1e-6)
    assert ds.attrs["inlet_density"] == pytest.approx(1.0, abs=1e-12)   # p0 = 0, J = J0
    assert ds.attrs["compaction"] == pytest.approx(ds.attrs["outlet_density"])
    rho = ds["rho"].values
    assert np.nanmin(rho) >= 1.0 - 1e-12 and np.nanmax(rho) > ds.attrs["outlet_density"] * 0.9


def lubrication_mass_flow(K: float, L: float, H: float, g: float, eta: float, p0: float) -> float:
    """The mass flow m (negative: downward) of the slender channel's lubrication law:
    m = rho (2 L^3 / (3 eta)) (dp/dy + rho g) const along y, rho = exp(p / K),
    p(0) = 0, p(H) = p0 (shooting on m)."""
    def top(m):
        rhs = lambda y, p: [-3 * eta * m / (2 * L ** 3 * np.exp(p[0] / K)) - np.exp(p[0] / K) * g]
        return solve_ivp(rhs, (0.0, H), [0.0], rtol=1e-12, atol=1e-14).y[0, -1] - p0
    return brentq(top, -10.0, 10.0, xtol=1e-15)


def test_a_slender_channel_follows_the_lubrication_law():
    """Stokes, constant eta, K = 0.5 (the density e^2 = 7.4 at the inlet's p0 = 1 and 1 at
    the outlet), 20 cells across the half-width.  The mass flow's error against the
    lubrication ODE is the plane Poiseuille flow rate's discretisation error at that
    resolution, 1.25e-3 (measured for the incompressible channel), plus what the slender
    approximation leaves out: measured 4.4e-4 at L/H = 0.2, 3.1e-6 at L/H = 0.1."""
    beyond = []
    for L, n in ((0.2, 100), (0.1, 200)):
        sc = fm.scene("channel", L=L, L0=L, n=n, p0=1.0, compressible=True, K=0.5, delta=0.0)
        ds = fm.solve(sc, progress=False)
        m = -float(fm.outlet(ds)["mass_outflow_rate"])
        exact = lubrication_mass_flow(0.5, L, sc.H, sc.g, sc.eta0, 1.0)
        beyond.append(abs(m / exact - 1) - 1.25e-3)
    assert 2e-4 < beyond[0] < 8e-4 and abs(beyond[1]) < 5e-5


def test_compaction_by_grinding_raises_the_outlet_density_and_slows_a_fed_outlet():
    """delta = 0.5 (ground grains pack closer), K = 1e3 (no compaction by pressure), the
    mass flow fixed by a feed of 0.2: measured outlet density 1.00002 -> 1.0329, mean
    outlet speed 0.49999 -> 0.48409 (the same mass in less volume).  Left free, gravity
    drives the denser medium harder: its outflow rises (the outlet speed 0.652 -> 0.730 at
    n = 20), so the slowing holds at a given mass flow, not for the free discharge."""
    plain, packed = (fm.solve(fm.scene("paper", n=20, compressible=True, K=1e3, delta=d,
                                       feed_rate=0.2), progress=False) for d in (0.0, 0.5))
    assert packed.attrs["outlet_density"] > 1.02 * plain.attrs["outlet_density"]
    speed = [float(fm.outlet(ds)["outflow_rate"]) / float(fm.outlet(ds)["width"])
             for ds in (plain, packed)]
    assert speed[1] < 0.98 * speed[0]
    for ds in (plain, packed):
        assert float(fm.outlet(ds)["mass_outflow_rate"]) == pytest.approx(0.2, rel=1e-7)


def test_describe_names_the_law_and_the_result_re_runs(compacting, tmp_path, monkeypatch,
                                                      capsys):
    from fipymodel.cli import main
    monkeypatch.chdir(tmp_path)
    again = fm.solve(fm.scene_from_attrs(compacting.attrs), progress=False)
    np.testing.assert_array_equal(again["rho"].values, compacting["rho"].values)
    assert main(["describe", "paper", "--set", "compressible=true", "--set", "K=2"]) == 0
    text = capsys.readouterr().out
    assert "rho = exp(p/K)*(1+delta*(J0-J)/(J0-1))" in text and "div(rho v) = 0" in text


@pytest.mark.parametrize("changes, words", [
    ({"transient": True, "solver": "simplec"},
     r"transient = true and solver='simplec' is not implemented: .* use solver='coupled'"),
    ({"transient": True, "solver": "simple"}, r"solver='simple' is not implemented"),
    ({"K": 0.0}, "K=0.0 is out of range"),
    ({"density": "exp(p/K)*(1 + w)"}, "unknown symbol 'w'"),
])
def test_what_a_compressible_medium_cannot_do_is_refused_by_name(changes, words):
    with pytest.raises(fm.ParameterError, match=words):
        fm.solve(fm.scene("paper", n=10, compressible=True, **changes), progress=False)


def test_a_diverging_compressible_solve_names_what_can_help_it():
    """A compressible medium's stop names what can help it: a transient start, a stiffer
    medium, the other face density (the hint of the Newton monitor)."""
    from fipymodel.solvers.newton import solve_newton
    model = fm.Model(fm.scene("paper", n=20, compressible=True, K=100.0, delta=3.0))
    with pytest.raises(fm.SolverDivergedError) as err:       # a cold start: diverged-nan
        solve_newton(model)
    assert "pseudo-transient start" in str(err.value) and "larger K" in str(err.value)
    assert "face_density='upwind'" in str(err.value)


def test_a_density_that_turns_non_positive_stops_by_name():
    with pytest.raises(fm.SolverDivergedError) as err:
        fm.solve(fm.scene("paper", n=10, compressible=True, density="p - 1"), progress=False)
    assert err.value.reason == "diverged-law"
    assert "density law 'p - 1' gave rho = -1 at cell 0 (p = 0)" in str(err.value)


def test_a_density_law_of_a_declared_field_takes_its_inlet_value_on_the_inflow():
    """rho = exp(p/K) (1 + 0.2 c) with c = 1 on the inlet (p0 = 0): the inflow density is
    the law at c = 1, 1.2 exactly (it took c = 0 on the inflow faces: 1.0), and the mass
    flow in = out."""
    sc = fm.scene("paper", n=10, compressible=True, K=100.0, density="exp(p/K)*(1 + 0.2*c)",
                  fields={"c": {"source": "0", "inlet": "1", "initial": "1"}})
    ds = fm.solve(sc, progress=False)
    assert ds.attrs["inlet_density"] == pytest.approx(1.2, abs=1e-12)
    assert ds.attrs["mass_inflow_rate"] == pytest.approx(ds.attrs["mass_outflow_rate"], rel=5e-7)
    assert np.nanmin(ds["c"].values) == pytest.approx(1.0, abs=1e-8)      # carried unchanged
