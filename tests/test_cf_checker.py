"""Every kind of result file passes a real CF checker, and results combine.

The checker is the IOOS compliance-checker's CF suite at CF-1.8
(``compliance-checker -t cf:1.8 -c strict``), offline: it ships its own CF
standard-name table (``compliance_checker/data/cf-standard-name-table.xml``)
and uses it when a file has no ``standard_name_vocabulary`` attribute, and
its units come from cf-units, whose wheel bundles UDUNITS-2.  Network access
is refused for the whole module, so a checker that tried to download a table
would fail here.

All three priorities count: errors (HIGH), warnings (MEDIUM) and
suggestions (LOW) must be 0, with one exception, ALLOWED below.
"""

import socket

import numpy as np
import pytest
import xarray as xr

import fipymodel as fm

pytest.importorskip("compliance_checker")
from compliance_checker.runner import CheckSuite  # noqa: E402

#: messages that are not CF rules but the checker's guesses from a name, with the reason
ALLOWED = {
    # compliance-checker 6 expects a dimension *named* "time" to be a CF time axis
    # (standard_name time, units of time since an epoch).  CF puts no meaning in
    # names; fipymodel's time is non-dimensional (units 1, no epoch), so it claims
    # no time axis, as CF requires of a coordinate without time units.
    "Coordinate variable 'time' should have standard_name='time', found: 'None'",
}


@pytest.fixture(scope="module", autouse=True)
def offline():
    """No network: the checker must work from the files it ships."""
    real = socket.socket.connect

    def refuse(self, address):
        raise OSError(f"tests/test_cf_checker.py is offline (tried to reach {address})")

    socket.socket.connect = refuse
    yield
    socket.socket.connect = real


#: the checker's priorities (``BaseCheck.HIGH`` ...), as its report names them
PRIORITIES = {3: "errors", 2: "warnings", 1: "suggestions"}


def cf_messages(path) -> dict:
    """{"errors": [...], "warnings": [...], "suggestions": [...]}: the messages of the
    failed CF-1.8 checks on ``path`` (HIGH, MEDIUM, LOW), ALLOWED left out."""
    suite = CheckSuite()
    suite.load_all_available_checkers()
    ds = suite.load_dataset(str(path))
    try:
        results = suite.run_all(ds, ["cf:1.8"], skip_checks=[])
    finally:
        ds.close()
    groups, crashed = results["cf:1.8"]
    assert not crashed, crashed                   # a check that raised
    out = {name: set() for name in PRIORITIES.values()}

    def walk(results):
        for result in results:
            if result.children:
                walk(result.children)
            elif _failed(result):
                out[PRIORITIES[result.weight]].update(m for m in result.msgs
                                                      if m not in ALLOWED)
    walk(groups)
    return {name: sorted(msgs) for name, msgs in out.items()}


def _failed(result) -> bool:
    value = result.value
    if isinstance(value, tuple):
        return value[0] < value[1]
    return not value


def _scene(name, **changes):
    return fm.scene(name, n=10, **changes)


KINDS = {
    "steady": lambda: fm.solve(_scene("paper")),
    "transient": lambda: fm.solve(_scene("paper-startup", t_end=0.5, snapshots=(0.25, 0.5))),
    "study": lambda: fm.sweep(_scene("channel"), p0=[0.0, 1.0], progress=False),
    "micropolar": lambda: fm.solve(_scene("channel-micropolar")),
    "thermal": lambda: fm.solve(_scene("channel-thermal")),
}


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cf")
    paths = {}
    for kind, make in KINDS.items():
        paths[kind] = folder / f"{kind}.nc"
        make().to_netcdf(paths[kind])
    return paths


@pytest.mark.parametrize("kind", list(KINDS))
def test_every_kind_of_file_passes_the_cf_1_8_checker(files, kind):
    found = cf_messages(files[kind])
    assert found == {"errors": [], "warnings": [], "suggestions": []}, found


def test_the_checker_would_see_what_it_found_before(tmp_path):
    """The checker is awake: the old layout's non-dimensional time axis (axis T,
    standard_name time, units 1) and a 64-bit integer are reported as errors."""
    ds = xr.Dataset({"v": (("time",), [1.0, 2.0], {"long_name": "v", "units": "1"}),
                     "n": ((), np.int64(10), {"long_name": "n", "units": "1"})},
                    coords={"time": ("time", [0.5, 1.0], {"long_name": "time", "units": "1",
                                                          "axis": "T", "standard_name": "time"})},
                    attrs={"Conventions": "CF-1.8", "title": "old layout", "history": "test"})
    ds["time"].encoding["_FillValue"] = None
    ds.to_netcdf(tmp_path / "old.nc")
    found = cf_messages(tmp_path / "old.nc")
    assert "time must be in a valid units format <unit> since <epoch> not 1" in found["errors"]
    assert "The variable n failed because the datatype is int64" in found["errors"], found


def test_every_file_says_conventions_and_strings_are_char_arrays(files):
    import netCDF4
    for kind, path in files.items():
        with netCDF4.Dataset(path) as nc:
            assert nc.getncattr("Conventions") == "CF-1.8", kind
            for var in nc.variables.values():
                assert var.dtype is not str, (kind, var.name)       # no vlen strings
                assert var.dtype != np.int64, (kind, var.name)
            if "time" in nc.variables:
                t = nc["time"]
                assert "standard_name" not in t.ncattrs() and "axis" not in t.ncattrs()
                assert t.units == "1" and t.long_name == "non-dimensional time"
        with xr.open_dataset(path) as back:                  # read back as text
            for name in ("snapshot_reason", "error", "case_scene", "viscosity"):
                if name in back:
                    assert isinstance(back[name].values.ravel()[0], str), (kind, name)
            for var in back.variables.values():
                assert len(var.attrs.get("long_name", "")) <= 60, (kind, var.name)


def test_three_results_with_different_lam_combine_keeping_each_lam(tmp_path):
    paths = []
    for k, lam in enumerate((0.05, 0.125, 0.2)):
        paths.append(tmp_path / f"r{k}.nc")
        fm.solve(fm.scene("paper", n=10, lam=lam)).to_netcdf(paths[-1])
    with xr.open_mfdataset(paths, combine="nested", concat_dim="case") as ds:
        np.testing.assert_array_equal(ds["lam"].values, [0.05, 0.125, 0.2])
        assert ds["eta0"].dims == ("case",) and ds["vx"].dims[0] == "case"
        assert list(ds["viscosity"].values) == ["exponential"] * 3
        eta = [float(np.nanmax(ds["eta"].isel(case=k))) for k in range(3)]
        assert len(set(eta)) == 3          # the fields are each run's, not the first's
    for path, lam in zip(paths, (0.05, 0.125, 0.2)):
        with fm.open_result(path) as one:                    # the attribute is kept too
            assert one.attrs["lam"] == lam == float(one["lam"])
            assert one["n"].dtype == np.int32 and one["inertia"].dtype == bool


def test_study_dtypes_and_geometry_once(files):
    with xr.open_dataset(files["study"]) as ds:
        assert ds["converged"].dtype == bool and ds["converged"].dims == ("p0",)
        assert ds["iterations"].dtype == np.int32 and np.all(ds["iterations"] > 0)
        for name in ("mask", "wall_length", "wall_normal_x", "wall_normal_y", "x", "y",
                     "wall_x", "wall_y", "inlet_x", "outlet_x"):
            assert "p0" not in ds[name].dims, name
        assert ds["vx"].dims == ("p0", "y", "x")
        np.testing.assert_array_equal(ds["p0"].values, [0.0, 1.0])
        assert float(ds["lam"]) == fm.SCENES["channel"].lam and ds["lam"].ndim == 0


def test_a_failed_case_is_false_with_the_documented_iteration_fill():
    from fipymodel.sweeps.sweep import FAILED_ITERATIONS
    ds = fm.sweep(fm.scene("paper", n=10), max_iterations=[1, 200], progress=False)
    failed = ds["error"].values != ""
    assert list(failed) == [True, False], "expected the one-iteration case to fail"
    assert ds["converged"].values.tolist() == [False, True]
    assert ds["converged"].dtype == bool and not ds["converged"].values[failed].any()
    assert ds["iterations"].dtype == np.int32
    assert np.all(ds["iterations"].values[failed] == FAILED_ITERATIONS)
    assert str(FAILED_ITERATIONS) in ds["iterations"].attrs["description"]
