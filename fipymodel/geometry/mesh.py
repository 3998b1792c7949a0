"""The masked rectangular grid: a FiPy mesh holding only the medium's cells.

A uniform grid of spacing ``h = 1 / n`` covers the rectangle
``[-L, L] x [0, H]`` of a plane section, or ``[0, L] x [0, H]``, the half
section of an axisymmetric one (x the radius); a cell is kept when its centre
lies strictly inside the medium (the shape's ``contains``: a ``Funnel`` or a
``Polygon``, or a user predicate).  Only the kept cells become a FiPy
``Mesh2D`` (no penalised full grid; a ``CylindricalMesh2D``, its areas and
volumes weighted by the radius, for the half section).  Its exterior faces are
split into named sets: ``inlet`` (y = H), ``outlet`` (y = 0), ``axis`` (x = 0
of a half section) and ``walls`` (everything else, stair-step faces included).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import fipy
from scipy import ndimage
from fipy.meshes.mesh2D import Mesh2D

from fipymodel.geometry.cylindrical import CylindricalMesh2D
from fipymodel.geometry.polygon import Polygon
from fipymodel.geometry.shapes import Funnel, GeometryError
from fipymodel.geometry.gridcheck import (MIN_OUTLET_CELLS, GridRepresentation,
                                          PolygonRepresentation, check_outlet_cells,
                                          full_grid_size)
from fipymodel.geometry.memory import check_memory

__all__ = ["MaskedGrid", "build_grid", "MIN_OUTLET_CELLS"]


@dataclass
class MaskedGrid:
    """A FiPy mesh of the kept cells plus the full-grid bookkeeping.

    Attributes
    ----------
    mesh : the FiPy mesh of the medium's cells only.
    n : cells per unit length; ``h = 1 / n``.
    nx, ny : size of the full rectangular grid.
    x, y : cell-centre coordinates of the full grid (1-D).
    mask : (ny, nx) bool, True for the medium's cells.
    cell_index : (ncells,) flat full-grid index ``j * nx + i`` of each kept cell.
    inlet, outlet, walls : FiPy face masks (exterior faces).
    axis : FiPy face mask of the axis (x = 0) of a half section; no face when plane.
    geometry : "plane" or "axisymmetric".
    representation : the represented widths and heights of the funnel
        (``gridcheck.GridRepresentation``) or the polygon's outlet
        (``gridcheck.PolygonRepresentation``); None for a user mask.
    """

    mesh: Mesh2D
    n: int
    h: float
    nx: int
    ny: int
    x: np.ndarray
    y: np.ndarray
    mask: np.ndarray
    cell_index: np.ndarray
    inlet: object
    outlet: object
    walls: object
    representation: GridRepresentation | PolygonRepresentation | None = None
    axis: object = None
    geometry: str = "plane"

    @property
    def axisymmetric(self) -> bool:
        return self.geometry == "axisymmetric"

    @property
    def number_of_cells(self) -> int:
        return int(self.mesh.numberOfCells)

    def to_full(self, values, fill=np.nan) -> np.ndarray:
        """Scatter per-cell values onto the (ny, nx) full grid."""
        full = np.full(self.ny * self.nx, fill, dtype=float)
        full[self.cell_index] = np.asarray(values, dtype=float)
        return full.reshape(self.ny, self.nx)

    def face_count(self, faces) -> int:
        return int(np.count_nonzero(np.asarray(faces)))

    def representation_attrs(self) -> dict:
        """Result attributes: the represented outlet (bottom row) and channel (top row) widths;
        a polygon's against its bottom edge, with its vertices as JSON text (``shape``)."""
        if self.representation is not None:
            return self.representation.attrs()
        return {"outlet_width_represented": float(self.mask[0].sum() * self.h),
                "channel_width_represented": float(self.mask[-1].sum() * self.h),
                "grid_note": "user mask: not compared with the funnel"}


def build_grid(geometry: Funnel | Polygon, n: int,
               inside: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
               linear_solver: str = "auto", kind: str = "plane") -> MaskedGrid:
    """Build the masked grid of ``geometry`` at ``n`` cells per unit length.

    Parameters
    ----------
    geometry : the crusher shape (``Funnel`` or ``Polygon``); its rectangle
        ``[-L, L] x [0, H]`` is gridded (``[0, L] x [0, H]`` when axisymmetric).
    n : cells per unit length (paper: n = 200, h = 0.005).
    inside : optional predicate ``inside(x, y) -> bool array`` replacing
        ``geometry.contains`` (any other mask of the rectangle).
    kind : "plane" or "axisymmetric" (the half section, x the radius).

    Any n that fits the rectangle is built; a ``Scene`` refuses the n that
    misrepresent the funnel (``gridcheck.check_grid``).  Raises
    ``InsufficientMemoryError`` before allocating the mesh when the estimated
    peak of a solve by ``linear_solver`` (direct or iterative path) exceeds
    the machine's memory (``memory.py``).
    """
    if not isinstance(n, (int, np.integer)) or isinstance(n, bool):
        raise GeometryError(f"grid parameter n={n!r} must be an integer")
    if n < 4:
        raise GeometryError(f"grid parameter n={n} must be at least 4")
    h = 1.0 / n
    half = kind == "axisymmetric"
    nx = full_grid_size(geometry.L, n, "L") if half else full_grid_size(2 * geometry.L, n, "2L")
    ny = full_grid_size(geometry.H, n, "H")
    representation = None
    if inside is None:
        representation = check_outlet_cells(geometry, n)
        inside = geometry.contains
    check_memory(0, n, rectangle_cells=nx * ny)           # before the mask and FiPy's grid
    left = 0.0 if half else -geometry.L
    xc = left + (np.arange(nx) + 0.5) * h
    yc = (np.arange(ny) + 0.5) * h
    X, Y = np.meshgrid(xc, yc)
    mask = np.asarray(inside(X, Y), dtype=bool)
    if mask.shape != (ny, nx):
        raise GeometryError("the mask predicate must return one value per cell centre")
    if not mask.any():
        raise GeometryError("the mask keeps no cell")
    check_connected(mask, h)
    keep = np.flatnonzero(mask.ravel())
    check_memory(keep.size, n, rectangle_cells=nx * ny, linear_solver=linear_solver)
    full = fipy.Grid2D(nx=nx, ny=ny, dx=h, dy=h)

    # Renumber faces and vertices of the kept cells (Grid2D ids run x-fastest).
    cell_faces = np.asarray(full.cellFaceIDs)[:, keep]
    used_faces, new_cell_faces = np.unique(cell_faces, return_inverse=True)
    new_cell_faces = new_cell_faces.reshape(cell_faces.shape)
    face_vertices = np.asarray(full.faceVertexIDs)[:, used_faces]
    used_vertices, new_face_vertices = np.unique(face_vertices, return_inverse=True)
    new_face_vertices = new_face_vertices.reshape(face_vertices.shape)
    vertex_coords = np.asarray(full.vertexCoords)[:, used_vertices].copy()
    vertex_coords[0] += left

    mesh = (CylindricalMesh2D if half else Mesh2D)(vertex_coords, new_face_vertices,
                                                    new_cell_faces)

    fx, fy = np.asarray(mesh.faceCenters)
    exterior = np.asarray(mesh.exteriorFaces)
    tol = 1e-9 * h
    inlet_mask = exterior & (np.abs(fy - geometry.H) < tol)
    outlet_mask = exterior & (np.abs(fy) < tol)
    axis_mask = exterior & (np.abs(fx) < tol) & ~inlet_mask & ~outlet_mask & half
    walls_mask = exterior & ~inlet_mask & ~outlet_mask & ~axis_mask
    as_faces = lambda m: fipy.FaceVariable(mesh=mesh, value=m, rank=0) > 0.5

    return MaskedGrid(mesh=mesh, n=int(n), h=h, nx=nx, ny=ny, x=xc, y=yc, mask=mask,
                      cell_index=keep, inlet=as_faces(inlet_mask),
                      outlet=as_faces(outlet_mask), walls=as_faces(walls_mask),
                      representation=representation, axis=as_faces(axis_mask), geometry=kind)


def check_connected(mask: np.ndarray, h: float) -> None:
    """GeometryError if the cells of ``mask`` (rows y, columns x) fall into parts that
    share no face: a neck narrower than a cell cuts the medium, and a part without
    its own inlet and outlet would have no flow through it (a singular system)."""
    labels, parts = ndimage.label(mask)                   # 4-connected: cells sharing a face
    if parts <= 1:
        return
    sizes = np.bincount(labels.ravel())[1:]
    rows = [np.flatnonzero((labels == k + 1).any(axis=1)) for k in range(parts)]
    spans = "; ".join(f"{int(size)} cells in y = [{r[0] * h:.3g}, {(r[-1] + 1) * h:.3g}]"
                      for size, r in zip(sizes, rows))
    raise GeometryError(f"on this grid (h = {h:.3g}) the medium falls into {parts} parts that "
                        f"share no cell face ({spans}): a neck of the shape is narrower than a "
                        "cell; use a larger n (h below the neck's width) or widen the neck")
