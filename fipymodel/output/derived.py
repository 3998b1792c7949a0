"""The numbers researchers report, from a result Dataset (also one read from a file).

    import fipymodel as fm
    ds = fm.solve(fm.scene("paper", n=50))
    fm.outlet(ds)["outflow_rate"], fm.outlet(ds)["mean_J"]     # sum F_f, sum F_f J_f / sum F_f
    fm.wall(ds)["force_y"]                                      # -sum_f t_f A_f over the walls
    fm.balance(ds)["mass_balance_error"]

Every result stores what these need on face dimensions (written by
:func:`boundary_variables`): the Rhie-Chow volume fluxes through the inlet
and outlet faces (``inlet_flux`` into the medium, ``outlet_flux`` out of it,
per unit depth; through the full turn 2 pi r_f h of each ring face of an
axisymmetric crusher), and on the wall faces the pressure as the solver
extrapolates it (``1.5 p_P - 0.5 p_Q``), the traction of
``fipymodel.balances.traction`` and the outward normals.  The functions work
on single results, transients (a ``time`` dimension) and studies (sweep
dimensions) alike: they reduce over the face dimension only.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from fipymodel.balances.traction import traction

__all__ = ["outlet", "wall", "balance", "boundary_variables", "HEADLINE", "FACE_DIMS",
           "headline_numbers"]

#: face dimensions of a result
FACE_DIMS = ("inlet_face", "outlet_face", "wall_face")

#: the headline numbers every result carries (attributes; variables along a study's
#: dimensions): name -> (long_name, units)
HEADLINE = {
    "inflow_rate": ("volume inflow rate through the inlet, sum of inlet_flux", "1"),
    "outflow_rate": ("volume outflow rate through the outlet, sum of outlet_flux", "1"),
    "mass_balance_error": ("|inflow - outflow| / max(inflow, outflow)", "1"),
    "outlet_mean_J": ("flux-weighted mean microinertia at the outlet", "1"),
    "outlet_mean_T": ("flux-weighted mean temperature rise at the outlet", "1"),
    "wall_force_x": ("x-force of the medium on the walls (per unit depth; 0 by symmetry "
                     "for an axisymmetric crusher)", "1"),
    "wall_force_y": ("y-force of the medium on the walls (per unit depth, or the full "
                     "turn of an axisymmetric crusher)", "1"),
    "dissipated_power": ("dissipated power, integral of Phi over the medium", "1"),
    "max_p": ("largest pressure in the medium", "1"),
    "min_J": ("smallest microinertia in the medium", "1"),
    "max_J": ("largest microinertia in the medium", "1"),
    "max_T": ("largest temperature rise in the medium", "1"),
    "converged": ("1 if the solver met its tolerance", "1"),
    "iterations": ("nonlinear iterations (steady) or Newton iterations of the last step", "1"),
    "wall_time_s": ("wall-clock time of the solve", "s"),
}


def _meta(long_name: str, units: str = "1") -> dict:
    return {"long_name": long_name, "units": units}


def full_turn(ds_or_grid) -> float:
    """2 pi for an axisymmetric result or grid (FiPy's areas and volumes are per radian),
    1 for a plane one."""
    kind = (ds_or_grid.attrs.get("geometry", "plane") if hasattr(ds_or_grid, "attrs")
            else ds_or_grid.geometry)
    return 2 * np.pi if kind == "axisymmetric" else 1.0


def boundary_variables(model, state) -> dict:
    """Face variables and coordinates of one state (see the module docstring):
    ``(data_vars, coords)`` for ``xr.Dataset``."""
    disc, ops = model.disc, model.disc.ops
    turn = full_turn(model.grid)
    centres = np.asarray(disc.mesh.faceCenters)
    inlet, out = np.flatnonzero(disc.inlet_faces), np.flatnonzero(disc.outlet_faces)
    inlet, out = inlet[np.argsort(centres[0, inlet])], out[np.argsort(centres[0, out])]
    walls = np.flatnonzero(disc.wall_faces & ~np.asarray(model.grid.axis, dtype=bool))
    t = traction(model.flow, state)
    on_wall = -t.total[:, walls]                 # force per area of the medium on the wall
    n = ops.normals[:, walls]
    tangent = _downstream_tangent(n, centres[0, walls])
    volume = state.flux if state.volume_flux is None else state.volume_flux
    data = {
        "inlet_flux": ("inlet_face", -turn * volume[inlet],
                       _meta("volume flux into the medium through the inlet face")),
        "outlet_flux": ("outlet_face", turn * volume[out],
                        _meta("volume flux out of the medium through the outlet face")),
        "wall_p": ("wall_face", t.pressure[walls],
                   _meta("pressure on the wall face (the solver's extrapolation)")),
        "wall_traction_x": ("wall_face", on_wall[0],
                            _meta("x-force per area of the medium on the wall")),
        "wall_traction_y": ("wall_face", on_wall[1],
                            _meta("y-force per area of the medium on the wall")),
        "wall_shear_stress": ("wall_face", np.sum(on_wall * tangent, axis=0),
                              _meta("tangential force per area of the medium on the wall, "
                                        "positive down (vertical faces) or towards x = 0 "
                                        "(horizontal faces)")),
        "wall_length": ("wall_face", turn * ops.areas[walls],
                        _meta("area of the wall face: its length per unit depth (plane), "
                              "2 pi r h (axisymmetric)")),
        "wall_normal_x": ("wall_face", n[0], _meta("outward normal of the medium, x")),
        "wall_normal_y": ("wall_face", n[1], _meta("outward normal of the medium, y")),
    }
    if state.volume_flux is not None:          # a compressible medium: its mass fluxes
        data["inlet_mass_flux"] = ("inlet_face", -turn * state.flux[inlet],
                                   _meta("mass flux into the medium through the inlet face"))
        data["outlet_mass_flux"] = ("outlet_face", turn * state.flux[out],
                                    _meta("mass flux out of the medium through the outlet face"))
    coords = {
        "inlet_x": ("inlet_face", centres[0, inlet], _meta("x of the inlet face centre")),
        "outlet_x": ("outlet_face", centres[0, out], _meta("x of the outlet face centre")),
        "wall_x": ("wall_face", centres[0, walls], _meta("x of the wall face centre")),
        "wall_y": ("wall_face", centres[1, walls], _meta("y of the wall face centre")),
    }
    return data, coords


def _downstream_tangent(n: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Unit tangents of wall faces: -e_y on vertical faces, towards x = 0 on horizontal ones."""
    vertical = np.abs(n[0]) > 0.5
    towards_axis = -np.sign(x)
    return np.array([np.where(vertical, 0.0, towards_axis), np.where(vertical, -1.0, 0.0)])


def _require(ds: xr.Dataset, names, what: str) -> None:
    missing = [name for name in names if name not in ds.variables]
    if missing:
        raise KeyError(f"{what} needs the variables {', '.join(missing)}, which this dataset "
                       f"lacks (format_version {ds.attrs.get('format_version', 'none')}: results "
                       "written before fipymodel 0.2 have no face variables; re-run the scene, "
                       "whose file is the attribute 'scene')")


def transported_fields(ds: xr.Dataset) -> list[str]:
    """The fields carried out of the outlet by the flow (the ``transported`` attribute)."""
    text = str(ds.attrs.get("transported", ""))
    return [name for name in (s.strip() for s in text.split(",")) if name and name in ds]


def outlet(ds: xr.Dataset) -> xr.Dataset:
    """Outflow rate, outlet width and centre, and the flux-weighted outlet mean
    ``sum_f F_f c_f / sum_f F_f`` of every transported field c (J, T, omega:
    upwind, so c_f is the bottom-row cell's value); a compressible medium's mass
    outflow and outlet density (mass over volume flow), its means weighted by the
    mass fluxes."""
    _require(ds, ("outlet_flux", "outlet_x"), "fm.outlet")
    F, x = ds["outlet_flux"], ds["outlet_x"]
    h = float(np.diff(ds["x"].values[:2])[0])
    rate = F.sum("outlet_face")
    round_ = full_turn(ds) != 1.0
    width = 2 * h * x.size if round_ else h * x.size
    out = {"outflow_rate": (rate, HEADLINE["outflow_rate"]),
           "width": (xr.DataArray(width), ("width (diameter) of the outlet on the grid", "1")),
           "centre": (xr.zeros_like(x.mean("outlet_face")) if round_ else x.mean("outlet_face"),
                      ("x of the outlet's centre", "1"))}
    if "outlet_mass_flux" in ds:
        mass = ds["outlet_mass_flux"].sum("outlet_face")
        out["mass_outflow_rate"] = (mass, ("mass outflow rate through the outlet", "1"))
        out["density"] = (mass / rate, ("mean density of the outflow, mass over volume flow",
                                        "1"))
        F, rate = ds["outlet_mass_flux"], mass
    bottom = ds.isel(y=0)
    for name in transported_fields(ds):
        c = bottom[name].sel(x=x, method="nearest")
        out[f"mean_{name}"] = ((F * c).sum("outlet_face", skipna=False) / rate,
                               (f"flux-weighted outlet mean of {name}",
                                ds[name].attrs.get("units", "1")))
    return _collect(out, "the outlet (y = 0)")


def wall(ds: xr.Dataset) -> xr.Dataset:
    """Wall pressure, shear stress and traction per wall face, and the total
    force of the medium on the walls ``force = -sum_f t_f A_f`` (per unit depth; for an
    axisymmetric crusher the axial force over the full turn, the radial parts cancelling)."""
    _require(ds, ("wall_p", "wall_traction_x", "wall_length"), "fm.wall")
    A = ds["wall_length"]
    radial = 0.0 if full_turn(ds) != 1.0 else 1.0
    out = {"p": (ds["wall_p"], None), "shear_stress": (ds["wall_shear_stress"], None),
           "traction_x": (ds["wall_traction_x"], None),
           "traction_y": (ds["wall_traction_y"], None),
           "force_x": (radial * (ds["wall_traction_x"] * A).sum("wall_face"),
                       HEADLINE["wall_force_x"]),
           "force_y": ((ds["wall_traction_y"] * A).sum("wall_face"), HEADLINE["wall_force_y"])}
    return _collect(out, "the walls")


def balance(ds: xr.Dataset) -> xr.Dataset:
    """Inflow, outflow, the mass balance error and (with Phi) the dissipated power."""
    _require(ds, ("inlet_flux", "outlet_flux"), "fm.balance")
    inflow, outflow = ds["inlet_flux"].sum("inlet_face"), ds["outlet_flux"].sum("outlet_face")
    if "outlet_mass_flux" in ds:              # what a compressible medium conserves
        inflow = ds["inlet_mass_flux"].sum("inlet_face")
        outflow = ds["outlet_mass_flux"].sum("outlet_face")
    scale = np.maximum(np.maximum(abs(inflow), abs(outflow)), 1e-300)
    out = {"inflow_rate": (inflow, HEADLINE["inflow_rate"]),
           "outflow_rate": (outflow, HEADLINE["outflow_rate"]),
           "mass_balance_error": (abs(inflow - outflow) / scale, HEADLINE["mass_balance_error"])}
    if "Phi" in ds:
        h = float(np.diff(ds["x"].values[:2])[0])
        volume = h * h * (full_turn(ds) * ds["x"] if full_turn(ds) != 1.0 else 1.0)
        out["dissipated_power"] = ((ds["Phi"] * volume).sum(("y", "x")),
                                   HEADLINE["dissipated_power"])
    return _collect(out, "the medium's balances")


def _collect(items: dict, where: str) -> xr.Dataset:
    data = {}
    for name, (value, meta) in items.items():
        da = value.copy()
        if meta is not None:
            da.attrs = {"long_name": meta[0], "units": meta[1]}
        data[name] = da
    return xr.Dataset(data, attrs={"description": f"derived quantities of {where}"})


def headline_numbers(ds: xr.Dataset) -> dict[str, float]:
    """The derived headline numbers of one solved state (attributes of its result)."""
    found = {"outlet_mean_J": outlet(ds).get("mean_J"), **{
        f"wall_{k}": v for k, v in wall(ds)[["force_x", "force_y"]].items()}}
    return {k: float(v) for k, v in found.items() if v is not None}
