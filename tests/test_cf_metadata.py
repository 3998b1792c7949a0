"""CF metadata of every built-in scene's result, read through cf-xarray.

cf-xarray is an accessor library, not a full CF checker: it finds the axes,
coordinates and flag meanings from the attributes, so these tests fail when
an attribute it needs is missing or malformed.  The provenance attributes
and the rules cf-xarray does not read (no attribute named like a variable,
no fill value on coordinates) are asserted directly.
"""

import datetime

import cf_xarray  # noqa: F401  (registers the .cf accessor)
import netCDF4
import numpy as np
import pytest
import xarray as xr

import fipymodel as fm

GLOBAL = ("title", "history", "date_created", "source", "references", "Conventions",
          "format_version")


def _small(name):
    """The scene at n = 10 (n = 20 for the slender channel, whose outlet needs 4 cells); a
    transient shortened to two snapshots."""
    sc = fm.SCENES[name]
    changes = dict(n=10 if sc.L0 >= 0.2 else 20)
    if sc.transient:
        changes.update(t_end=0.5, snapshots=(0.25, 0.5))
    return fm.scene(name, **changes)


@pytest.fixture(scope="module")
def results():
    return {name: fm.solve(_small(name)) for name in fm.SCENES}


@pytest.mark.parametrize("name", list(fm.SCENES))
def test_no_earth_or_time_axes_claimed_and_mask_flags_are_found_by_cf_xarray(results, name):
    """x and y are positions in the crusher's vertical plane and time is
    non-dimensional: no coordinate claims a CF axis (X/Y would ask for latitude
    and longitude, T for units of time since an epoch; tests/test_cf_checker.py
    runs the CF checker); the mask's flags are found."""
    ds = results[name]
    assert ds.cf.axes == {}
    for coord in ("x", "y", "time"):
        if coord in ds.coords:
            assert "axis" not in ds[coord].attrs and "standard_name" not in ds[coord].attrs
    if "time" in ds.dims:
        assert ds["time"].attrs["units"] == "1"
        assert ds["time"].attrs["long_name"] == "non-dimensional time"
    assert ds["mask"].cf.is_flag_variable
    inside = ds["mask"].cf == "inside_medium"
    assert int(inside.sum()) == ds.attrs["number_of_cells"]
    assert int((ds["mask"].cf == "outside_medium").sum()) == ds["mask"].size - int(inside.sum())


@pytest.mark.parametrize("name", list(fm.SCENES))
def test_provenance_units_and_no_clashing_names(results, name):
    ds = results[name]
    for key in GLOBAL:
        assert key in ds.attrs, key
    assert ds.attrs["Conventions"].startswith("CF-")
    created = datetime.datetime.strptime(ds.attrs["date_created"], "%Y-%m-%dT%H:%M:%SZ")
    assert abs(datetime.datetime.utcnow() - created) < datetime.timedelta(hours=1)
    assert ds.attrs["history"].startswith(ds.attrs["date_created"])
    assert f"fipymodel.scene({name!r}" in ds.attrs["history"]
    assert "doi:10.1007/s00161-021-00973-w" in ds.attrs["references"]
    assert "FiPy" in ds.attrs["source"] and fm.__version__ in ds.attrs["source"]
    _only_parameters_named_like_variables(ds)
    for var in ds.variables:
        assert ds[var].attrs.get("long_name"), var
        if ds[var].dtype.kind not in "Ob":             # text and switches have no units
            assert ds[var].attrs.get("units"), var


def _only_parameters_named_like_variables(ds):
    """An attribute named like a variable is a scene parameter, kept as both: its
    0-d variable holds the attribute's value (other code reads the attribute)."""
    for key in [k for k in ds.attrs if k in ds.variables]:
        assert key in fm.PARAMETERS and ds[key].ndim == 0, key
        value = ds[key].item()
        assert value == ds.attrs[key] or (isinstance(value, bool)
                                          and int(value) == ds.attrs[key]), key


def test_coordinates_have_no_fill_value_in_the_file(results, tmp_path):
    path = tmp_path / "startup.nc"
    results["paper-startup"].to_netcdf(path)
    with netCDF4.Dataset(path) as nc:
        for name in ("x", "y", "time", "outlet_x", "wall_x"):
            assert "_FillValue" not in nc[name].ncattrs(), name
        assert "_FillValue" in nc["vx"].ncattrs()       # fields keep NaN outside the medium


def test_a_study_file_is_cf_too(tmp_path):
    ds = fm.sweep(fm.scene("channel", n=10), p0=[0.0, 1.0], progress=False)
    assert ds.cf.axes == {} and ds["mask"].cf.is_flag_variable
    assert ds.attrs["history"].endswith("p0=[0.0, 1.0])") and "fipymodel.sweep(" in ds.attrs["history"]
    _only_parameters_named_like_variables(ds)
    assert "p0" not in ds.attrs and ds["p0"].dims == ("p0",)
    for var in ds.data_vars:
        assert ds[var].attrs.get("long_name"), var
    ds.to_netcdf(tmp_path / "study.nc")
    with xr.open_dataset(tmp_path / "study.nc") as back:
        np.testing.assert_array_equal(back["p0"].values, [0.0, 1.0])


#: attribute families help(fm.solve) names by their pattern
FAMILIES = ("residual_", "time_", "effective_relax_", "heating_continuation_", "continuation_",
            "coarse_", "linear_")


def test_help_of_solve_lists_every_variable_and_attribute(results):
    """help(fm.solve) names every variable and attribute of every built-in
    scene's result (scene parameters and the report's families by pattern)."""
    doc = fm.solve.__doc__
    for name, ds in results.items():
        for var in ds.variables:
            if var in fm.PARAMETERS and ds[var].ndim == 0:   # the scene parameters, 0-d
                continue
            assert f"``{var}``" in doc, (name, var)
        for key in ds.attrs:
            if key in fm.PARAMETERS or key.startswith(FAMILIES):
                continue
            assert f"``{key}``" in doc, (name, key)
