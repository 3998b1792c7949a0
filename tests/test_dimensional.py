"""Dimensional inputs -> the paper's groups (docs/model.md section 2 scalings)."""

import math

import numpy as np
import pytest

import fipymodel as fm
from fipymodel.scenes.dimensional import nondimensional, scales
from fipymodel.scenes.files import scene_to_toml

#: a 2 m crusher of a 1500 kg/m^3 medium (SI)
CRUSHER = dict(rho0=1500.0, G=9.81, H=2.0, H1=1.4, L=1.0, L0=0.4, alpha0=1e-3,
               eta_min=50.0, eta_max=500.0)


def test_the_groups_satisfy_the_consistency_check():
    """alpha g = H / H1 for any inputs (the paper: 1.575 * 0.907 = 1 / 0.7)."""
    rng = np.random.default_rng(1)
    for _ in range(20):
        d = {k: float(v) for k, v in zip(CRUSHER, rng.uniform(0.5, 2.0, len(CRUSHER)))}
        d["L0"], d["H1"] = 0.5 * d["L"], 0.7 * d["H"]
        nd = nondimensional(d)
        assert math.isclose(nd["alpha"] * nd["g"], d["H"] / d["H1"], rel_tol=1e-13)
        assert nd["H"] == 1.0 and math.isclose(nd["L0"], d["L0"] / d["H"], rel_tol=1e-15)


def test_poiseuille_in_si_units_from_a_dimensional_channel():
    """A gravity-driven channel 2 m wide, Eta = 50 Pa s: the solved non-dimensional
    outflow times the velocity and length scales is the dimensional Poiseuille rate
    Q = (2/3) rho0 G L^3 / Eta = 196.2 m^2/s, to the discretisation error (measured
    2.0 %, 0.50 %, 0.125 % at n = 10, 20, 40: second order)."""
    inputs = {**CRUSHER, "L0": 1.0, "H1": 2.0}
    sc = fm.dimensional_scene("channel", inputs=inputs, n=20)
    ds = fm.solve(sc)
    s = scales(inputs)
    rate = ds.attrs["outflow_rate"] * s["velocity_m_s"] * s["length_m"]
    exact = 2 / 3 * inputs["rho0"] * inputs["G"] * inputs["L"] ** 3 / inputs["eta_min"]
    assert rate == pytest.approx(exact, rel=0.006)
    assert fm.scene_from_attrs(ds.attrs).dimensional == sc.dimensional


def test_a_scene_file_takes_a_dimensional_table():
    text = 'base = "paper"\nn = 20\n[dimensional]\n' + "\n".join(
        f"{k} = {v!r}" for k, v in CRUSHER.items())
    sc = fm.scene_from_toml(text=text)
    assert sc.g == pytest.approx(nondimensional(CRUSHER)["g"], rel=1e-15)
    assert dict(sc.dimensional) == CRUSHER
    assert fm.scene_from_toml(text=scene_to_toml(sc)) == sc       # both are stored
    with pytest.raises(fm.ParameterError, match="g=1.0 differs from"):
        fm.scene_from_toml(text=text.replace("n = 20", "n = 20\ng = 1.0"))


def test_dimensional_errors_name_the_input():
    with pytest.raises(fm.ParameterError, match="need eta_max as well"):
        nondimensional({k: v for k, v in CRUSHER.items() if k != "eta_max"})
    with pytest.raises(fm.ParameterError, match=r"rho0=-1.0 must be a positive number \(in kg m-3\)"):
        nondimensional({**CRUSHER, "rho0": -1.0})
    with pytest.raises(fm.ParameterError, match="unknown dimensional input 'rho'"):
        nondimensional({**CRUSHER, "rho": 1.0})
    sc = fm.dimensional_scene("paper", inputs=CRUSHER, n=20)
    with pytest.raises(fm.ParameterError, match="g=1.0 differs from"):
        sc.replace(g=1.0)
