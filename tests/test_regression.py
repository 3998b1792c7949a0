"""Stored small results (tests/data/regression) against a fresh solve, field by field.

An unintended change anywhere (grid rule, laws, boundary conditions, solver
answer) shows up here.  Regenerate with ``python tests/regression_cases.py``
only on purpose, with the reason in the commit message.
"""

import numpy as np
import pytest
import xarray as xr

from regression_cases import CASES, DATA, FIELDS, NUMBERS, RTOL, THERMAL_NUMBERS, case_scene


@pytest.mark.parametrize("name", list(CASES))
def test_fields_equal_the_stored_result(name):
    stored = xr.load_dataset(DATA / f"{name}.nc")
    ds = fm_solve(name)
    assert np.array_equal(ds["mask"].values, stored["mask"].values)
    for field in FIELDS:
        if field not in stored:
            assert field not in ds
            continue
        new, old = ds[field].values, stored[field].values
        assert np.array_equal(np.isnan(new), np.isnan(old)), field
        scale = np.nanmax(np.abs(old))
        if field in ("vx", "vy"):
            # a velocity component is measured against the speed: the straight
            # channel's vx is zero but for rounding (1e-16 of vy), and its
            # rounding bits are not a result
            scale = max(np.nanmax(np.abs(stored["vx"].values)), np.nanmax(np.abs(stored["vy"].values)))
        elif field == "p":
            # the pressure against the scenes' pressure scale (1: p0 or the weight of the
            # column, as for max_p below): a gravity-driven channel's p is zero but for
            # rounding (1.7e-15), and its rounding bits are not a result
            scale = max(scale, 1.0)
        err = np.nanmax(np.abs(new - old)) / scale
        assert err <= RTOL, f"{field}: relative max difference {err:.2e} > {RTOL:g}"
    scale = max(abs(stored.attrs["max_p"]), abs(stored.attrs["min_p"]), 1.0)
    for key in NUMBERS:
        assert ds.attrs[key] == pytest.approx(stored.attrs[key], rel=RTOL, abs=RTOL * scale)
    # the energy balance's numbers (T >= 0 and int Phi > 0: each against itself)
    for key in THERMAL_NUMBERS:
        assert (key in ds.attrs) == (key in stored.attrs), key
        if key in stored.attrs:
            assert ds.attrs[key] == pytest.approx(stored.attrs[key], rel=RTOL, abs=0.0), key


def fm_solve(name):
    import fipymodel as fm
    return fm.solve(case_scene(name))
