"""A FiPy mesh of an axisymmetric section: face areas and cell volumes weighted by the
radius, as FiPy's ``CylindricalGrid2D`` weighs them, on any masked 2-D mesh.

With x the radius r >= 0 and y the axial coordinate z, each face's area is its
plane length times the radius r_f of its centre and each cell's volume its plane
area times the radius r_c of its centre (per radian: the 2 pi of a full turn is
left out, as in FiPy), so FiPy's ``DiffusionTerm`` and convection terms become the
cylindrical ``(1/r) d/dr (r Gamma d phi/dr) + d/dz (Gamma d phi/dz)`` and
``div(phi v)``.  Faces on the axis (r = 0) have zero area: nothing flows through
the axis.  Distances and normals stay those of the plane mesh.
"""

from __future__ import annotations

import numpy as np
from fipy.meshes.mesh2D import Mesh2D

__all__ = ["CylindricalMesh2D"]


class CylindricalMesh2D(Mesh2D):
    """``Mesh2D(vertex_coords, face_vertices, cell_faces)`` with r-weighted areas and volumes.

    The face areas are the plane lengths times r_f; FiPy derives every other area
    (scaled, projected, the aspect ratios) from them.  FiPy's cell volume is the
    divergence sum sum_f x_f A_f n_x, which with r-weighted areas is
    sum_f x_f^2 L_f n_x = 2 r_c |cell| exactly on cells with vertical and horizontal
    faces (x is constant on each vertical face): half of it is the volume r_c |cell|."""

    def _calcFaceAreas(self):
        return super()._calcFaceAreas() * np.asarray(self.faceCenters[0])

    def _calcCellVolumes(self):
        return 0.5 * super()._calcCellVolumes()
