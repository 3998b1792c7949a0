"""Stiff and extreme scenes converge with sound fields or stop with a named reason.

The full table is ``studies/stability_extremes.py``; these are its cheap cases
at n = 25.
"""

import math

import numpy as np
import pytest

import fipymodel as fm


def check_sound(ds, low=1.0):
    """No NaN, mass balance to 1e-6, low <= J <= J0 (compression-only)."""
    last = ds.isel(time=-1) if "time" in ds.dims else ds
    inside = last["mask"].values == 1
    for name in ("vx", "vy", "p", "J"):
        assert np.all(np.isfinite(last[name].values[inside])), name
    assert ds.attrs["converged"] == 1
    if ds.attrs["inflow_rate"] > 0:
        assert ds.attrs["mass_balance_error"] < 1e-6
    J = last["J"].values[inside]
    assert J.min() >= low - 1e-9 and J.max() <= ds.attrs["J0"] + 1e-9


@pytest.mark.parametrize("alpha", [1e3, 1e5])
def test_stiff_sink_steady(alpha):
    check_sound(fm.solve(fm.scene("paper", n=25, alpha=alpha)))


def test_stiff_sink_with_large_time_step():
    ds = fm.solve(fm.scene("paper-startup", n=25, alpha=1e5, dt=1.0, adaptive_dt=False,
                           t_end=3.0, snapshots=()))
    check_sound(ds, low=0.0)                 # the empty crusher starts at J = 0
    assert ds.attrs["steps"] == 3


def test_no_driving_force_with_grinding_gives_rest_and_fresh_grains():
    ds = fm.solve(fm.scene("paper", n=25, g=0.0, p0=0.0))
    inside = ds["mask"].values == 1
    assert np.abs(ds["vy"].values[inside]).max() < 1e-14
    assert np.allclose(ds["J"].values[inside], 20.0)


@pytest.mark.parametrize("changes", [dict(eta_star=1e4, lam=2.0), dict(eta0=1e-3)])
def test_extreme_cases_converge_or_stop_with_reason(changes):
    try:
        ds = fm.solve(fm.scene("paper", n=25, **changes))
    except fm.SolverDivergedError as exc:
        assert exc.reason.startswith(("diverged", "max-iterations"))
        assert "Hint" in str(exc) and exc.residuals
    else:
        check_sound(ds)


@pytest.mark.parametrize("name, value", [("eta0", math.nan), ("g", math.inf), ("alpha", -1.0),
                                         ("J0", 0.5)])
def test_non_finite_or_out_of_range_parameters_are_rejected(name, value):
    with pytest.raises(fm.ParameterError, match=name):
        fm.scene("paper", **{name: value})
