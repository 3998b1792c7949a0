"""The case store checks every file it reuses: damaged ones are solved again, with a warning."""

import logging

import numpy as np
import pytest
import xarray as xr

import fipymodel as fm
from fipymodel.sweeps.casestore import CHECKSUM_ATTR, CaseStore, case_checksum
from fipymodel.sweeps.sweep import EXECUTION_ATTRS, plan_cases

BASE = fm.scene("channel", n=8, grinding="compression-only")     # with J, solved in 0.1 s
AXES = {"lam": [0.05, 0.1, 0.2]}


def _computed(ds):
    out = ds.drop_vars([v for v in ds.data_vars if v.startswith(("wall_time", "time_"))])
    out.attrs = {k: v for k, v in ds.attrs.items() if k not in EXECUTION_ATTRS}
    return out


@pytest.fixture(scope="module")
def first(tmp_path_factory):
    store = tmp_path_factory.mktemp("store")
    return store, fm.sweep(BASE, store=store, workers=1, progress=False, **AXES)


def test_checksum_survives_the_netcdf_round_trip_and_sees_one_changed_value(first):
    store, _ = first
    case = plan_cases(BASE, AXES)[2][0]
    ds = xr.load_dataset(store / f"{case.key}.nc")
    stored = ds.attrs.pop(CHECKSUM_ATTR)
    assert stored == case_checksum(case.key, ds)
    cell = tuple(np.argwhere(np.isfinite(ds["J"].values))[0])
    ds["J"][cell] = np.nextafter(ds["J"].values[cell], np.inf)      # one ulp, one cell
    assert stored != case_checksum(case.key, ds)


def test_checksum_of_a_one_element_array_attribute_survives_netcdf(tmp_path):
    """netCDF hands a one-element array attribute (coarse_levels = [20]) back as a
    scalar; the checksum must not call such a file damaged (it did, for every
    grid-sequenced case of a study)."""
    ds = xr.Dataset({"J": ("x", np.arange(3.0))}, attrs={"coarse_levels": np.array([20])})
    before = case_checksum("key", ds)
    ds.to_netcdf(tmp_path / "case.nc")
    back = xr.load_dataset(tmp_path / "case.nc")
    assert np.ndim(back.attrs["coarse_levels"]) == 0          # what netCDF does
    assert case_checksum("key", back) == before


def test_truncated_altered_and_unchecked_files_are_solved_again(first, tmp_path, caplog):
    """A truncated file made every rerun crash; an edited one (J = 123.456) was silently
    used.  Both, and a file without checksum, are now moved aside and recomputed."""
    store, fresh = first
    damaged = tmp_path / "store"
    damaged.mkdir()
    cases = plan_cases(BASE, AXES)[2]
    files = [store / f"{c.key}.nc" for c in cases]
    targets = [damaged / f.name for f in files]
    data = files[0].read_bytes()
    targets[0].write_bytes(data[: len(data) // 2])                     # truncated
    edited = xr.load_dataset(files[1])
    edited["J"] = edited["J"].where(np.isnan(edited["J"]), 123.456)     # altered, readable
    edited.to_netcdf(targets[1])
    unchecked = xr.load_dataset(files[2])
    del unchecked.attrs[CHECKSUM_ATTR]                                  # older version / by hand
    unchecked.to_netcdf(targets[2])
    with caplog.at_level(logging.WARNING, logger="fipymodel"):
        again = fm.sweep(BASE, store=damaged, workers=1, progress=False, **AXES)
    assert again.attrs["cases_run"] == 3
    for target, reason in zip(targets, ["cannot be read", "does not match its checksum",
                                        "has no checksum"]):
        assert f"{target} {reason}" in caplog.text
        assert (damaged / (target.name + ".damaged")).exists()
    assert float(again["J"].max()) < 20.0 + 1e-9                       # J <= J0 again
    xr.testing.assert_identical(_computed(again), _computed(fresh))
    rerun = fm.sweep(BASE, store=damaged, workers=1, progress=False, **AXES)
    assert rerun.attrs["cases_run"] == 0


def test_an_edited_failure_verdict_is_solved_again(tmp_path, caplog):
    scene = BASE.replace(max_iterations=2)
    case = plan_cases(scene, {"lam": [0.1]})[2][0]
    with CaseStore(tmp_path) as store:
        store.save(case, "failed", "max-iterations at iteration 2")
        assert store.load(case) == (None, "max-iterations at iteration 2")
        path = tmp_path / f"{case.key}.failed"
        path.write_text(path.read_text().replace("iteration 2", "iteration 3"))
        with caplog.at_level(logging.WARNING, logger="fipymodel"):
            assert store.load(case) is None
    assert "does not match its checksum" in caplog.text and not path.exists()
