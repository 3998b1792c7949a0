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

    The weights are applied after the plane construction, because FiPy derives the
    plane cell volumes from the plane face areas (weighting those first would count
    the radius twice)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        r_face = np.asarray(self.faceCenters[0])
        self._faceAreas = self._faceAreas * r_face
        self._scaledFaceAreas = self._scale["area"] * self._faceAreas
        self._areaProjections = self.faceNormals * self._faceAreas
        self._orientedAreaProjections = self._calcOrientedAreaProjections()
        self._faceAspectRatios = self._calcFaceAspectRatios()
        self._cellAreas = self._calcCellAreas()
        self._cellNormals = self._calcCellNormals()

    def _calcCellVolumes(self):
        return super()._calcCellVolumes() * np.asarray(self._calcCellCenters()[0])
