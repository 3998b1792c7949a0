"""The whole scene in a file and in every result: user parameters, law texts, re-runs."""

import numpy as np
import pytest

import fipymodel as fm
from fipymodel.cli import main
from fipymodel.scenes.files import scene_to_toml

POWER_LAW = "eta0 + (eta_star - eta0) * J**(-n_exp)"


def test_user_parameters_are_declared_checked_and_replaced():
    s = fm.scene("paper", user_parameters={"n_exp": 2})
    assert s.user == {"n_exp": 2.0} and s.replace(n_exp=3).user == {"n_exp": 3.0}
    with pytest.raises(fm.ParameterError, match="'lam' clashes with the scene parameter"):
        fm.scene("paper", user_parameters={"lam": 2.0})
    with pytest.raises(fm.ParameterError, match="'J' clashes with a field"):
        fm.scene("paper", user_parameters={"J": 2.0})
    with pytest.raises(fm.ParameterError, match=r"user parameter n_exp=nan must be a finite"):
        fm.scene("paper", user_parameters={"n_exp": float("nan")})
    with pytest.raises(fm.ParameterError, match="unknown parameter 'm_exp'.*user parameters: n_exp"):
        s.replace(m_exp=1.0)


def test_a_scene_file_holds_user_parameters_and_law_texts():
    s = fm.scene("paper", n=30, viscosity=POWER_LAW, user_parameters={"n_exp": 2.0})
    text = scene_to_toml(s)
    assert "[parameters]\nn_exp = 2.0" in text and POWER_LAW in text
    back = fm.scene_from_toml(text=text)
    assert back == s
    assert fm.scene_from_toml(text=text, overrides={"n_exp": 3.0}).user == {"n_exp": 3.0}
    with pytest.raises(fm.ParameterError, match=r"\[parameters\] table"):
        fm.scene_from_toml(text='base = "paper"\nn_exp = 2.0')


def test_a_result_reruns_what_made_it():
    """run -> netCDF -> scene_from_attrs -> run: identical fields, for a scene with an
    expression law and a user parameter."""
    s = fm.scene("paper", n=20, viscosity=POWER_LAW, user_parameters={"n_exp": 1.5})
    ds = fm.solve(s)
    assert ds.attrs["scene"] == scene_to_toml(s)
    again = fm.solve(fm.scene_from_attrs(ds.attrs))
    for field in ("vx", "vy", "p", "J"):
        assert np.array_equal(ds[field].values, again[field].values, equal_nan=True), field


def test_a_callable_law_is_named_unstorable():
    def my_law(J):
        return 0.01 + 0 * J
    ds = fm.solve(fm.scene("channel", n=10, viscosity=my_law))
    assert ds.attrs["scene"].startswith("not storable: ") and "my_law" in ds.attrs["scene"]
    with pytest.raises(fm.ParameterError, match="viscosity=user:my_law"):
        fm.scene_from_attrs(ds.attrs)


def test_cli_sets_a_user_parameter_of_a_scene_file(tmp_path, capsys):
    path = tmp_path / "power.toml"
    path.write_text(f'base = "paper"\nn = 20\nviscosity = "{POWER_LAW}"\n[parameters]\nn_exp = 2.0\n')
    out = tmp_path / "power.nc"
    assert main(["run", str(path), "--set", "n_exp=1.5", "--out", str(out), "--quiet"]) == 0
    import xarray as xr
    with xr.open_dataset(out) as ds:
        assert fm.scene_from_attrs(ds.attrs).user == {"n_exp": 1.5}
    assert main(["run", str(path), "--set", "m_exp=1.5", "--quiet"]) == 2
    assert "unknown key 'm_exp'" in capsys.readouterr().err


def test_a_user_parameter_is_a_sweep_axis_and_each_case_keeps_its_scene():
    s = fm.scene("paper", n=20, viscosity=POWER_LAW, user_parameters={"n_exp": 1.0})
    study = fm.sweep(s, n_exp=[1.0, 2.0], progress=False)
    assert list(study["n_exp"].values) == [1.0, 2.0]
    texts = list(study["case_scene"].values)
    assert [fm.scene_from_toml(text=t).user for t in texts] == [{"n_exp": 1.0}, {"n_exp": 2.0}]
    # a larger n_exp makes eta fall faster with J > 1: a thinner medium flows faster
    outflow = study["outflow_rate"].values
    assert outflow[1] > outflow[0]
    with pytest.raises(fm.ParameterError, match="unknown parameter 'm_exp'"):
        fm.sweep(s, m_exp=[1.0], progress=False)


SPEC = __import__("pathlib").Path(__file__).parents[1] / "studies" / "specs" / "power_law_slanted.toml"


def test_the_readme_scene_file_round_trips_with_its_polygon():
    """run -> scene_from_attrs -> run: identical fields for the README's scene file
    (an expression law, a user parameter and a non-symmetric polygon)."""
    # residuals 1e-10: the mass balance is asserted below the solver's own stop
    # (at 1e-8 the last iterate's balance depends on the Newton path: 1.3e-9)
    sc = fm.scene_from_toml(SPEC, overrides={"n": 20, "tolerance": 1e-10})
    assert sc.shape[3] == (-0.2, 0.0) and sc.user == {"n_exp": 0.8}
    ds = fm.solve(sc)
    assert ds.attrs["converged"] == 1 and ds.attrs["mass_balance_error"] < 1e-9
    again = fm.solve(fm.scene_from_attrs(ds.attrs))
    for field in ("vx", "vy", "p", "J", "eta"):
        assert np.array_equal(ds[field].values, again[field].values, equal_nan=True), field


def test_an_expression_law_is_a_sweep_axis():
    s = fm.scene("paper", n=20, user_parameters={"n_exp": 0.8})
    study = fm.sweep(s, viscosity=["exponential", POWER_LAW], progress=False)
    assert list(study["viscosity"].values) == ["exponential", POWER_LAW]
    laws = [fm.scene_from_toml(text=t).viscosity for t in study["case_scene"].values]
    assert laws == ["exponential", POWER_LAW]
    # the demo's finding at n = 20: the power law flows about a third more
    assert study["outflow_rate"].values[1] > 1.2 * study["outflow_rate"].values[0]


def test_cli_takes_a_law_expression_with_set(tmp_path, capsys):
    """--set 'grinding=...' gives the expression; the result stores its text, and a
    syntax error is reported with its column (exit 2, before solving)."""
    out = tmp_path / "expr.nc"
    law = "-alpha*Max(p, 0)*(J - 1)"
    assert main(["run", "paper", "--n", "20", "--set", f"grinding={law}", "--out", str(out),
                 "--quiet"]) == 0
    import xarray as xr
    with xr.open_dataset(out) as ds:
        assert ds.attrs["grinding"] == law and ds.attrs["converged"] == 1
    assert main(["run", "paper", "--n", "20", "--set", "grinding=-alpha*(J - 1", "--quiet"]) == 2
    assert "column" in capsys.readouterr().err
