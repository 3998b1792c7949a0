"""Scene files: round trips through TOML and through a result's attributes."""

import numpy as np
import pytest
import xarray as xr

import fipymodel as fm
from fipymodel.cli import main


def test_toml_round_trip_of_every_built_in_scene():
    for name in fm.SCENES:
        sc = fm.scene(name, n=30, lam=0.2)
        assert fm.scene_from_toml(text=fm.scene_to_toml(sc)) == sc


def test_result_reruns_from_its_own_attributes(tmp_path, capsys):
    """run -> save the scene from the result -> run again: the same fields."""
    first = tmp_path / "first.nc"
    assert main(["run", "paper", "--n", "20", "--set", "lam=0.2", "--quiet", "--out", str(first)]) == 0
    ds1 = xr.load_dataset(first)
    scene = fm.scene_from_attrs(ds1.attrs)
    assert scene == fm.scene("paper", n=20, lam=0.2)
    path = tmp_path / "again.toml"
    path.write_text(fm.scene_to_toml(scene))
    second = tmp_path / "second.nc"
    assert main(["run", str(path), "--quiet", "--out", str(second)]) == 0
    ds2 = xr.load_dataset(second)
    for name in ("vx", "vy", "p", "J"):
        assert np.allclose(ds1[name].values, ds2[name].values, rtol=0, atol=1e-12, equal_nan=True)


def test_base_scene_and_overrides():
    sc = fm.scene_from_toml(text='base = "channel"\nn = 40\np0 = 0.5\n')
    assert sc.L0 == 0.5 and sc.n == 40 and sc.p0 == 0.5 and sc.viscosity == "constant"


@pytest.mark.parametrize("text, words", [
    ('etaa = 1\n', "unknown key 'etaa'"),
    ('eta0 = "high"\n', "eta0='high' must be a number"),
    ('n = 2.5\n', "n=2.5 must be an integer"),
    ('inertia = 1\n', "inertia=1 must be true or false"),
    ('lam = -1\n', "lam=-1.0 is out of range"),
    ('base = "moon"\n', "base='moon' is not a built-in scene"),
    ('n = \n', "not valid TOML"),
])
def test_bad_scene_files(text, words):
    with pytest.raises(fm.ParameterError, match=words.replace("(", r"\(").replace(")", r"\)")):
        fm.scene_from_toml(text=text)


def test_user_callables_cannot_be_written():
    with pytest.raises(fm.ParameterError, match="user callable"):
        fm.scene_to_toml(fm.scene("paper", viscosity=lambda J: J))


def wedge(x, y):
    """A user mask touching the inlet and the outlet."""
    return np.abs(x) < 0.2 + 0.3 * y


def my_viscosity(J):
    return 0.01 + 0 * J


def my_production(J, p):
    return -(J - 1) * np.maximum(p, 0)


def test_a_result_made_with_a_user_mask_cannot_be_rerun_from_its_attributes(tmp_path):
    path = tmp_path / "masked.nc"
    fm.solve(fm.scene("channel", n=10, mask=wedge)).to_netcdf(path)
    attrs = xr.load_dataset(path).attrs
    assert attrs["mask_parameter"] == "user:wedge"   # "mask" is the variable
    with pytest.raises(fm.ParameterError, match="mask=user:wedge"):
        fm.scene_from_attrs(attrs)


@pytest.mark.parametrize("changes, names", [
    (dict(viscosity=my_viscosity), ["viscosity=user:my_viscosity"]),
    (dict(grinding=my_production), ["grinding=user:my_production"]),
    (dict(grinding="none", J_field=lambda x, y: 1 + x), ["J_field=user:<lambda>"]),
    (dict(mask=wedge, viscosity=my_viscosity), ["mask=user:wedge", "viscosity=user:my_viscosity"]),
])
def test_callables_are_named_when_a_scene_cannot_be_restored(changes, names):
    attrs = fm.scene("paper", n=20, **changes).parameters()
    with pytest.raises(fm.ParameterError, match="hold only by name") as err:
        fm.scene_from_attrs(attrs)
    assert all(name in str(err.value) for name in names)


def test_attributes_of_an_older_result_with_a_named_mask_are_refused():
    """Results written before the 'user:' prefix stored the bare function name."""
    attrs = {**fm.scene("paper", n=20).parameters(), "mask": "circle"}
    with pytest.raises(fm.ParameterError, match="mask=circle"):
        fm.scene_from_attrs(attrs)
