"""A result of a dimensional scene in SI units: :func:`to_si`.

A scene made from SI inputs (``fm.dimensional_scene``, a scene file's
``[dimensional]`` table) records its scales in the result's attributes
(``scale_length_m``, ``scale_velocity_m_s``, ``scale_pressure_Pa``,
``scale_time_s``, ``scale_viscosity_Pa_s``; see
``fipymodel.output.dataset.scale_attrs`` and MODEL.md section 2).  ``to_si``
multiplies each variable by the product of scales its kind needs and writes
its CF (UDUNITS) unit string.

Plain multiplication: every field is a power product of the five scales, so
a units library (pint, pint-xarray, cf-units) would only re-derive the unit
strings written below; cf-units checks them in tests/test_units.py.
"""

from __future__ import annotations

import xarray as xr

from fipymodel.parameter import ParameterError

__all__ = ["SI_UNITS", "to_si"]

#: variable -> (CF units in SI, the scales it is multiplied by)
SI_UNITS = {
    "x": ("m", ("length",)), "y": ("m", ("length",)),
    "inlet_x": ("m", ("length",)), "outlet_x": ("m", ("length",)),
    "wall_x": ("m", ("length",)), "wall_y": ("m", ("length",)),
    "wall_length": ("m", ("length",)),
    "time": ("s", ("time",)),
    "vx": ("m s-1", ("velocity",)), "vy": ("m s-1", ("velocity",)),
    "p": ("Pa", ("pressure",)), "wall_p": ("Pa", ("pressure",)),
    "wall_traction_x": ("Pa", ("pressure",)), "wall_traction_y": ("Pa", ("pressure",)),
    "wall_shear_stress": ("Pa", ("pressure",)),
    "eta": ("Pa s", ("viscosity",)),
    "omega": ("s-1", ("rate",)), "half_vorticity": ("s-1", ("rate",)),
    # per unit depth of the plane flow: velocity times face length
    "inlet_flux": ("m2 s-1", ("velocity", "length")),
    "outlet_flux": ("m2 s-1", ("velocity", "length")),
    # dissipation per volume: pressure scale over time scale
    "Phi": ("W m-3", ("pressure", "rate")),
}
#: what an axisymmetric result's face variables are instead: the full turn's areas and flows
ROUND_SI_UNITS = {
    "wall_length": ("m2", ("length", "length")),
    "inlet_flux": ("m3 s-1", ("velocity", "length", "length")),
    "outlet_flux": ("m3 s-1", ("velocity", "length", "length")),
}
#: attribute of each scale (``rate`` is 1 / time)
SCALES = {"length": "scale_length_m", "velocity": "scale_velocity_m_s",
          "pressure": "scale_pressure_Pa", "time": "scale_time_s",
          "viscosity": "scale_viscosity_Pa_s"}


def to_si(ds: xr.Dataset) -> xr.Dataset:
    """A copy of the result ``ds`` with its fields, face variables and coordinates in
    SI units (vx, vy in m s-1, p in Pa, eta in Pa s, x, y in m, time in s, ...; see
    SI_UNITS); variables without a scale (J, T, mask, the scene parameters) are
    left as they are and named in the attribute ``si_not_converted``.

    ParameterError for a result without scales (a non-dimensional scene)."""
    missing = [attr for attr in SCALES.values() if attr not in ds.attrs]
    if missing:
        raise ParameterError(
            f"this result has no SI scales (no attribute {missing[0]}): its scene "
            f"{ds.attrs.get('name', '?')!r} is non-dimensional, so its fields have no units "
            "to convert to; make the scene from SI inputs (fm.dimensional_scene(base, "
            "inputs={...}) or a scene file's [dimensional] table) and solve it again")
    factor = {name: float(ds.attrs[attr]) for name, attr in SCALES.items()}
    factor["rate"] = 1.0 / factor["time"]
    out = ds.copy()
    converted, left = [], []
    table = ({**SI_UNITS, **ROUND_SI_UNITS} if ds.attrs.get("geometry") == "axisymmetric"
             else SI_UNITS)
    for name in list(out.variables):
        if name in table:
            units, scales = table[name]
            scale = 1.0
            for s in scales:
                scale *= factor[s]
            attrs = dict(out[name].attrs, units=units)
            attrs["long_name"] = str(attrs.get("long_name", name))
            values = out[name].variable * scale
            values.attrs = attrs
            if name in out.coords:
                out = out.assign_coords({name: values})
            else:
                out[name] = values
            out[name].encoding = dict(ds[name].encoding)
            converted.append(name)
        elif out[name].ndim > 0 and name != "mask":
            left.append(name)
    out.attrs.update(units_system="SI", si_converted=", ".join(converted),
                     si_not_converted=", ".join(left) or "none")
    return out
