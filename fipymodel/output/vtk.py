"""VTK export for ParaView: the medium's cells as quads, every grid field as cell data.

    import fipymodel as fm
    fm.to_vtk(fm.solve(fm.scene("paper", n=50)), "paper.vtu")      # one .vtu
    fm.to_vtk(transient, "startup.vtu")           # startup_0000.vtu, ... and startup.pvd
    fm.to_vtk(study, "case.vtu", sel={"lam": 0.2})                  # one case of a study

The cells are the medium's (``mask == 1``); the points are their corners
(from the x, y cell centres and the spacing), a corner shared by cells
written once; the cell data are every data variable on ``(y, x)`` except the
mask (1 on every exported cell), in their own dtype (float64), so the
values read back equal the Dataset's, and the vector ``velocity``
(vx, vy, 0: three components, as ParaView's glyphs and stream tracers take
it).  The field data (``<FieldData>`` of the ``.vtu``, one value each) are
the snapshot's ``time`` (transients) and the scene's parameters that are
numbers (``n``, ``lam``, ``eta0``, ...; a study's case by its swept values;
the user parameters too; switches and laws, which are not numbers, are left
out; an axisymmetric result adds ``axisymmetric = 1``: its cells are the half section
0 <= r <= L, x the radius, which ParaView's Rotational Extrusion revolves about the
axis).  The files are VTK XML (``.vtu``,
written by meshio, zlib-compressed binary).  A transient becomes one
``.vtu`` per snapshot and a ``.pvd`` collection naming each with its time,
the file ParaView opens as a time series; the ``.pvd`` is written here
(meshio's ``TimeSeriesWriter`` writes XDMF, not ``.pvd``).  Every file is
written atomically (``storage.write_file``): a full disk or a kill leaves
the previous file, and a failed write raises OutputError naming it.  meshio
writes no field data to a ``.vtu``: it is added to meshio's XML here (ASCII
``DataArray`` elements, which meshio and ParaView read back).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
import xarray as xr

from fipymodel.scenes.parameters import ParameterError
from fipymodel.output.selection import (GRID_DIMS, cell_edges, grid_fields, medium_mask,
                                        select_case)
from fipymodel.output.storage import check_output_path, write_file, write_text

__all__ = ["to_vtk", "cell_quads", "field_data"]


def cell_quads(ds: xr.Dataset) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """``(points, quads, (j, i))`` of the medium's cells.

    ``points`` ``(k, 3)``: the corners used (z = 0); ``quads`` ``(m, 4)``:
    each cell's corners counter-clockwise from the lower left; ``(j, i)``:
    the cells' row and column indices in ``(y, x)``, in the order of ``quads``.
    """
    j, i = np.nonzero(medium_mask(ds))
    xe, ye = cell_edges(ds["x"].values), cell_edges(ds["y"].values)
    width = xe.size
    corners = np.stack([j * width + i, j * width + i + 1,
                        (j + 1) * width + i + 1, (j + 1) * width + i], axis=1)
    used, inverse = np.unique(corners, return_inverse=True)
    row, column = np.divmod(used, width)
    points = np.column_stack([xe[column], ye[row], np.zeros(used.size)])
    return points, inverse.reshape(corners.shape), (j, i)


def _number(value) -> float | None:
    """``value`` as a finite float if it is a number (not a boolean, not text), else None."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def field_data(ds: xr.Dataset) -> dict[str, float]:
    """The ``.vtu``'s field data of one case and snapshot ``ds``: ``time`` (a transient's
    snapshot) and every scene parameter that is a number, by name (the attributes; a
    swept value from the case's coordinate; the user parameters from their JSON)."""
    from fipymodel.scenes.files import RENAMED_ATTRS
    from fipymodel.scenes.parameters import PARAMETERS
    out = {}
    for name, parameter in PARAMETERS.items():
        if parameter.kind in (int, float):
            value = _number(ds.attrs.get(RENAMED_ATTRS.get(name, name)))
            if value is not None:
                out[name] = value
    try:
        user = json.loads(str(ds.attrs.get("user_parameters", "none")))
    except ValueError:
        user = None
    if isinstance(user, dict):
        out.update({k: v for k, v in ((k, _number(v)) for k, v in user.items())
                    if v is not None})
    if ds.attrs.get("geometry") == "axisymmetric":
        out["axisymmetric"] = 1.0
    for name, coord in ds.coords.items():           # a study's case, a transient's snapshot
        if coord.ndim == 0 and name not in GRID_DIMS:
            value = _number(coord.item())
            if value is not None:
                out[str(name)] = value
    return out


def _with_field_data(xml: str, values: dict[str, float]) -> str:
    """meshio's .vtu text with a ``<FieldData>`` of one Float64 per entry of ``values``."""
    if not values:
        return xml
    arrays = "".join(f'<DataArray type="Float64" Name={quoteattr(name)} NumberOfTuples="1" '
                     f'format="ascii">{value!r}</DataArray>\n' for name, value in values.items())
    head, tag, tail = xml.partition("<UnstructuredGrid>")
    if not tag:
        raise ValueError("meshio's .vtu has no <UnstructuredGrid> element")
    return f"{head}{tag}\n<FieldData>\n{arrays}</FieldData>{tail}"


def _write_vtu(ds: xr.Dataset, path: Path, mesh) -> None:
    """One .vtu, written atomically (``storage.write_file``: a failed write keeps the
    previous file)."""
    import meshio
    points, quads, (j, i) = mesh
    cell_data = {}
    for name in grid_fields(ds):
        da = ds[name]
        if set(da.dims) != set(GRID_DIMS):
            raise ParameterError(f"{name!r} has the dimensions {da.dims}; a VTK file holds "
                                 "one (y, x) plane per field: select one case and time first")
        cell_data[name] = [da.transpose(*GRID_DIMS).values[j, i]]
    if "vx" in cell_data and "vy" in cell_data and "velocity" not in cell_data:
        vx, vy = cell_data["vx"][0], cell_data["vy"][0]
        cell_data["velocity"] = [np.column_stack([vx, vy, np.zeros_like(vx)])]
    vtu = meshio.Mesh(points, [("quad", quads)], cell_data=cell_data)
    size = points.nbytes + quads.nbytes + sum(v[0].nbytes for v in cell_data.values())
    values = field_data(ds)

    def write(tmp):
        meshio.write(tmp, vtu, file_format="vtu")
        tmp.write_text(_with_field_data(tmp.read_text(encoding="utf-8"), values),
                       encoding="utf-8")

    write_file(path, write, size_hint=size, what="VTK file")


def to_vtk(ds: xr.Dataset, path, sel: dict | None = None, time=None) -> Path:
    """Write ``ds`` (one case, see :func:`~fipymodel.output.selection.select_case`) for ParaView.

    ``path`` ends in ``.vtu``.  A steady result (or a transient with ``time``
    given, the nearest snapshot) is written to ``path``; a transient to
    ``STEM_0000.vtu``, ``STEM_0001.vtu``, ... beside it and the collection
    ``STEM.pvd`` naming each file with its time.  A study needs ``sel``;
    without it the message names its dimensions and values.  Returns the
    file to open: the ``.vtu`` or the ``.pvd``.
    """
    path = Path(path)
    if path.suffix.lower() != ".vtu":
        raise ParameterError(f"path={str(path)!r} must end in .vtu (a transient is written as "
                             "STEM_0000.vtu, ... and STEM.pvd)")
    check_output_path(path, "path", example="result.vtu")
    ds = select_case(ds, sel, time=time)
    mesh = cell_quads(ds)
    if "time" not in ds.dims:
        _write_vtu(ds, path, mesh)
        return path
    times = ds["time"].values
    digits = max(4, len(str(times.size - 1)))
    entries = []
    for k, t in enumerate(times):
        name = f"{path.stem}_{k:0{digits}d}.vtu"
        _write_vtu(ds.isel(time=k), path.with_name(name), mesh)
        entries.append(f'    <DataSet timestep="{float(t)!r}" part="0" file={quoteattr(name)}/>')
    pvd = path.with_suffix(".pvd")
    write_text("\n".join(['<?xml version="1.0"?>',
                          '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
                          "  <Collection>", *entries, "  </Collection>", "</VTKFile>", ""]), pvd)
    return pvd
