"""SI units of a dimensional scene: its scales in the result, fm.to_si, the CLI.

The scales are computed here from the inputs, independently of
fipymodel.scenes.dimensional (MODEL.md section 2: pc = rho0 G H1, rate =
alpha0 pc, velocity = rate H, pressure = rate^2 H^2 rho0, viscosity =
rate H^2 rho0, time = 1 / rate).
"""

import math

import numpy as np
import pytest

import fipymodel as fm
from fipymodel.cli import main

INPUTS = dict(rho0=1500.0, G=9.81, H=2.0, H1=1.4, L=1.0, L0=0.4, alpha0=1e-3,
              eta_min=50.0, eta_max=500.0)


def expected_scales(d):
    pc = d["rho0"] * d["G"] * d["H1"]
    rate = d["alpha0"] * pc
    return {"length": d["H"], "velocity": rate * d["H"], "time": 1.0 / rate,
            "pressure": rate ** 2 * d["H"] ** 2 * d["rho0"],
            "viscosity": rate * d["H"] ** 2 * d["rho0"]}


@pytest.fixture(scope="module")
def result():
    return fm.solve(fm.dimensional_scene("paper", inputs=INPUTS, n=10))


def test_the_result_records_its_scales(result):
    s = expected_scales(INPUTS)
    a = result.attrs
    assert math.isclose(a["scale_length_m"], s["length"], rel_tol=1e-14)
    assert math.isclose(a["scale_velocity_m_s"], s["velocity"], rel_tol=1e-14)
    assert math.isclose(a["scale_pressure_Pa"], s["pressure"], rel_tol=1e-14)
    assert math.isclose(a["scale_time_s"], s["time"], rel_tol=1e-14)
    assert math.isclose(a["scale_viscosity_Pa_s"], s["viscosity"], rel_tol=1e-14)
    # the scales are one consistent set: viscosity * velocity / length is a pressure
    assert math.isclose(s["viscosity"] * s["velocity"] / s["length"], s["pressure"],
                        rel_tol=1e-12)


def test_to_si_multiplies_by_the_scales_and_names_si_units(result):
    s = expected_scales(INPUTS)
    si = fm.to_si(result)
    for name, scale, units in (("vx", s["velocity"], "m s-1"), ("vy", s["velocity"], "m s-1"),
                               ("p", s["pressure"], "Pa"), ("eta", s["viscosity"], "Pa s"),
                               ("x", s["length"], "m"), ("y", s["length"], "m"),
                               ("wall_p", s["pressure"], "Pa")):
        np.testing.assert_allclose(si[name].values, result[name].values * scale, rtol=1e-14,
                                   err_msg=name)
        assert si[name].attrs["units"] == units, name
    # the viscosity in SI lies between the inputs' eta_min and eta_max (the law's range)
    eta = si["eta"].values[np.isfinite(si["eta"].values)]
    assert eta.min() >= INPUTS["eta_min"] * (1 - 1e-9)
    assert eta.max() <= INPUTS["eta_max"] * (1 + 1e-9)
    # the channel's half-width in metres is the input L (cell centres inside it)
    assert si["x"].values.max() < INPUTS["L"] and si["x"].values.max() > 0.9 * INPUTS["L"]
    assert "J" in si.attrs["si_not_converted"] and si.attrs["units_system"] == "SI"
    assert result["vx"].attrs["units"] == "1"                # the original is left as it was


def test_the_si_unit_strings_are_udunits_and_of_the_right_kind():
    cf_units = pytest.importorskip("cf_units")
    from fipymodel.output.units import SI_UNITS
    kinds = {"m s-1": "m/s", "Pa": "kg m-1 s-2", "Pa s": "kg m-1 s-1", "m": "m", "s": "s",
             "s-1": "1/s", "m2 s-1": "m^2/s", "W m-3": "kg m-1 s-3"}
    for name, (units, _) in SI_UNITS.items():
        unit = cf_units.Unit(units)
        assert unit.is_convertible(cf_units.Unit(kinds[units])), (name, units)
        assert math.isclose(unit.convert(1.0, cf_units.Unit(kinds[units])), 1.0), name


def test_a_transient_time_in_seconds():
    sc = fm.dimensional_scene("paper-startup", inputs=INPUTS, n=10, t_end=0.5,
                              snapshots=(0.25, 0.5))
    ds = fm.solve(sc)
    si = fm.to_si(ds)
    np.testing.assert_allclose(si["time"].values, [0.25 * expected_scales(INPUTS)["time"],
                                                   0.5 * expected_scales(INPUTS)["time"]])
    assert si["time"].attrs["units"] == "s"


def test_a_non_dimensional_result_is_refused():
    ds = fm.solve(fm.scene("channel", n=10))
    assert not [k for k in ds.attrs if k.startswith("scale_")]
    with pytest.raises(fm.ParameterError, match="no SI scales.*non-dimensional.*dimensional"):
        fm.to_si(ds)


def test_describe_prints_the_scales_and_parameters_the_dimensional_inputs(tmp_path, capsys):
    toml = tmp_path / "si.toml"
    toml.write_text(fm.scene_to_toml(fm.dimensional_scene("paper", inputs=INPUTS, n=10)))
    assert main(["describe", str(toml)]) == 0
    out = capsys.readouterr().out
    s = expected_scales(INPUTS)
    assert f"scale_velocity_m_s = {s['velocity']:.6g}" in out
    assert f"scale_pressure_Pa = {s['pressure']:.6g}" in out
    assert main(["parameters"]) == 0
    out = capsys.readouterr().out
    assert "[dimensional]" in out
    for name, (unit, _) in fm.scenes.dimensional.DIMENSIONAL_INPUTS.items():
        assert any(line.split()[:2] == [name, unit.split()[0]] for line in out.splitlines()
                   if line.startswith("  ")), name


def test_a_round_crushers_flows_are_cubic_metres_per_second():
    """The cone's face flows and wall areas are the full turn's: m3 s-1 and m2, and the
    outflow in SI is the non-dimensional one times U L^2."""
    ds = fm.solve(fm.dimensional_scene("cone-crusher", inputs=INPUTS, n=10))
    si = fm.to_si(ds)
    assert si["outlet_flux"].attrs["units"] == "m3 s-1" and si["wall_length"].attrs["units"] == "m2"
    U, L = ds.attrs["scale_velocity_m_s"], ds.attrs["scale_length_m"]
    assert float(si["outlet_flux"].sum()) == pytest.approx(
        float(fm.outlet(ds)["outflow_rate"]) * U * L * L, rel=1e-12)
    cf_units = pytest.importorskip("cf_units")
    assert cf_units.Unit(si["outlet_flux"].attrs["units"]).is_convertible("m^3/s")
