"""Prescribed velocities on the inlet and outlet cuts and a feed rate: exact solutions with
the velocity given on both cuts, the feed's flow, re-runs, every path, and the refusals."""

import numpy as np
import pytest

import fipymodel as fm
from conftest import observed_order
from fipymodel.cli import main

#: plane Poiseuille with centre speed 0.1 (downward), and its Hagen-Poiseuille twin
PLANE = ["0", "-0.1*(1 - x**2/L**2)"]
ROUND = ["0", "-0.1*(1 - x**2/L**2)"]


def profile_error(name: str, n: int, **changes) -> tuple[float, object]:
    """Max |vy - exact| / 0.1 with both cuts prescribed (a closed domain: zero-mean p)."""
    ds = fm.solve(fm.scene(name, n=n, inlet_velocity=PLANE, outlet_velocity=PLANE, **changes),
                  progress=False)
    assert ds.attrs["converged"] == 1
    x = ds["x"].values
    exact = -0.1 * (1 - x ** 2 / 0.5 ** 2)
    return float(np.nanmax(np.abs(ds["vy"].values - exact[None, :])) / 0.1), ds


@pytest.mark.parametrize("name", ["channel", "pipe"])
def test_both_cuts_prescribed_give_the_developed_profile(name):
    """The parabola on both cuts of a straight channel (pipe) is the exact plane
    (Hagen-Poiseuille) flow inside, with the pressure gradient dp/dy = -k eta V0 / L^2 - g
    that drives it (k = 2 plane, 4 round; V0 = -0.1).  Measured max velocity errors at
    n = 10, 20, 40: channel 6.6e-3, 2.1e-3, 5.7e-4 (orders 1.66, 1.86, rising towards 2:
    the discrete developed profile differs from the prescribed exact one by O(h^2), a
    layer at each cut); pipe 7.9e-3, 2.2e-3, 5.6e-4 (1.87, 1.94).  The pressure is fixed
    by its zero mean, as the attribute says; its slope over the middle half of the rows is
    within 2 % of the exact one at n = 40 (measured 1.5 % channel)."""
    errors = []
    for n in (10, 20, 40):
        error, ds = profile_error(name, n)
        errors.append(error)
    assert observed_order([10, 20, 40], errors) >= 1.6 and errors[-1] < 1e-3
    assert "zero mean" in ds.attrs["pressure_reference"]
    p, sc = ds["p"].values, fm.scene(name)
    slope = -(2 if name == "channel" else 4) * sc.eta0 * -0.1 / sc.L ** 2 - sc.g
    rows = np.nanmean(p, axis=1)
    assert abs(np.nanmean(p)) < 1e-10
    middle = np.diff(rows)[len(rows) // 4: -len(rows) // 4] / float(ds.attrs["h"])
    assert np.mean(middle) == pytest.approx(slope, rel=2e-2)


@pytest.mark.parametrize("name, rate, profile", [
    ("paper", 0.1, "uniform"), ("paper", 0.1, "parabolic"), ("cone-crusher", 0.02, "uniform")])
def test_a_feed_rate_is_the_inflow_and_the_outflow(name, rate, profile):
    """The discrete inflow is the feed rate exactly; the outflow equals it to the solver's
    tolerance; J still enters at J0 through the fed inlet (feeds below the free
    discharge, 0.26 and 0.035 at n = 20, so that the top cells are not ground: a cone fed
    at 0.1 is pressed to p = 2.7 and ground to J = 9.3 in its top row)."""
    ds = fm.solve(fm.scene(name, n=20, feed_rate=rate, feed_profile=profile), progress=False)
    b = fm.balance(ds)
    assert float(b["inflow_rate"]) == pytest.approx(rate, rel=1e-12)
    assert float(b["outflow_rate"]) == pytest.approx(rate, rel=1e-7)
    assert np.nanmax(ds["J"].values) == pytest.approx(20.0, rel=1e-3)
    # the inlet faces' speed: the flux over the face's area (h, or 2 pi r h)
    x, h = ds["inlet_x"].values, float(ds.attrs["h"])
    area = h * (2 * np.pi * x if ds.attrs["geometry"] == "axisymmetric" else 1.0)
    speed = ds["inlet_flux"].values / area
    edge = np.abs(x).max() + h / 2
    shape = np.ones_like(x) if profile == "uniform" else 1 - (x / edge) ** 2
    np.testing.assert_allclose(speed / speed.max(), shape / shape.max(), rtol=1e-12)


def test_every_path_reaches_the_same_fed_answer():
    """Coupled Newton, SIMPLEC and a transient run to its steady state agree."""
    sc = fm.scene("channel", n=10, feed_rate=0.05, feed_profile="parabolic")
    coupled = fm.solve(sc, progress=False)["vy"].values
    simplec = fm.solve(sc.replace(solver="simplec"), progress=False)["vy"].values
    late = fm.solve(sc.replace(transient=True, t_end=5.0, snapshots=(5.0,)),
                    progress=False)["vy"].isel(time=-1).values
    scale = np.nanmax(np.abs(coupled))
    assert np.nanmax(np.abs(simplec - coupled)) < 1e-6 * scale
    assert np.nanmax(np.abs(late - coupled)) < 1e-6 * scale


def test_a_fed_result_re_runs_from_its_attributes_and_the_command_line(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    ds = fm.solve(fm.scene("channel", n=10, inlet_velocity=PLANE), progress=False)
    again = fm.solve(fm.scene_from_attrs(ds.attrs), progress=False)
    np.testing.assert_array_equal(again["vy"].values, ds["vy"].values)
    assert main(["run", "channel", "--n", "10", "--quiet", "--out", "a.nc",
                 "--set", 'inlet_velocity=["0", "-0.1*(1 - x**2/L**2)"]']) == 0
    np.testing.assert_array_equal(fm.open_result("a.nc")["vy"].values, ds["vy"].values)


@pytest.mark.parametrize("changes, words", [
    ({"outlet_velocity": ["0", "0.1"]}, "enters the medium through the outlet"),
    ({"inlet_velocity": ["0", "0.1"]}, "leaves the medium through the inlet"),
    ({"inlet_velocity": ["0", "-0.1"], "outlet_velocity": ["0", "-0.2"]}, "differ by"),
    ({"feed_rate": 0.1, "inlet_velocity": ["0", "-0.1"]}, "both prescribe the inlet"),
    ({"inlet_velocity": ["0"]}, "must be two expressions"),
    ({"inlet_velocity": ["0", "-u"]}, "unknown symbol 'u'"),
    ({"feed_rate": -1.0}, "feed_rate"),
])
def test_bad_prescriptions_are_refused_by_name(changes, words):
    with pytest.raises(fm.ParameterError, match=words):
        fm.solve(fm.scene("channel", n=10, **changes), progress=False)
