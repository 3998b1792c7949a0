"""Transient start-up: implicit Euler with adaptive dt reaches the steady state."""

import numpy as np
import pytest

import fipymodel as fm


@pytest.fixture(scope="module")
def startup():
    return fm.solve(fm.scene("paper-startup", n=20))


def test_snapshots_and_time_dimension(startup):
    ds = startup
    assert list(ds["time"].values) == pytest.approx([0.00105, 0.0525, 0.105, 105.0])
    assert ds["vx"].dims == ("time", "y", "x")
    assert ds.attrs["initial_state"] == "empty"
    assert ds.attrs["steps"] < 200                    # not 10^5 steps of 0.001


def test_late_snapshot_matches_steady_solution(startup):
    """Relative max difference below 1e-5 (both solved to residuals 1e-8)."""
    steady = fm.solve(fm.scene("paper", n=20))
    late = startup.isel(time=-1)
    for name in ("vx", "vy", "p", "J"):
        diff = np.nanmax(np.abs(late[name].values - steady[name].values))
        assert diff <= 1e-5 * np.nanmax(np.abs(steady[name].values)), name


def test_vx_appears_first_in_the_funnel(startup):
    """MODEL.md item 8: at t = 0.00105 the horizontal velocity lives in the funnel."""
    early = startup.isel(time=0)
    vx = np.abs(early["vx"])
    assert float(vx.where(early.y < 0.3).max()) > 5 * float(vx.where(early.y > 0.6).max())


def test_fixed_dt_run_from_filled_crusher():
    sc = fm.scene("paper-startup", n=20, adaptive_dt=False, dt=0.01, t_end=0.05,
                  snapshots=(0.02, 0.05), initial="filled")
    ds = fm.solve(sc)
    assert ds.attrs["steps"] == 5 and ds.attrs["largest_dt"] == pytest.approx(0.01)
    J = ds["J"].isel(time=-1).values
    J = J[np.isfinite(J)]
    assert J.min() >= 1 - 1e-9 and J.max() <= 20 + 1e-9


def test_attributes_describe_the_last_snapshot(startup):
    last = startup.isel(time=-1)
    assert startup.attrs["max_p"] == pytest.approx(float(np.nanmax(last["p"].values)))
    assert startup.attrs["min_J"] == pytest.approx(float(np.nanmin(last["J"].values)))


def test_stiff_step_from_a_filled_crusher_is_not_called_a_divergence():
    """A filled start at rest has residual ~1e-17: the first Newton update of a
    step must not trip the growth test (it did, at alpha = 1e3 with fixed dt)."""
    ds = fm.solve(fm.scene("paper-startup", n=10, alpha=1e3, initial="filled",
                           adaptive_dt=False, dt=0.01, t_end=0.1, snapshots=()))
    assert ds.attrs["steps"] == 10 and ds.attrs["largest_dt"] == 0.01
    J = ds["J"].values[np.isfinite(ds["J"].values)]
    assert J.min() >= 1 - 1e-9 and J.max() <= ds.attrs["J0"] + 1e-9
    assert ds["vx"].attrs["long_name"] == "horizontal velocity" and ds["mask"].dims == ("y", "x")
