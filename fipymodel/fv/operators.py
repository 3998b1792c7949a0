"""Finite-volume face operators on a FiPy mesh, as sparse matrices.

FiPy's terms cover the diffusion, convection, transient and source parts of
the equations.  What a collocated pressure-velocity coupling needs beyond
them (Gauss cell gradients, face interpolation, face gradients with their
tangential part, the Rhie-Chow face flux) is written here once, as affine
operators ``x -> M @ x + c`` built from the mesh's connectivity.  This is the
only module that reads FiPy's private mesh attributes (``_faceAreas``,
``_cellDistances``); ``tests/test_fvops.py`` pins them against FiPy's own
``grad`` and ``DiffusionTerm``.

Sign convention: a face's normal points from its first cell to its second
(outward on the boundary); ``S`` (cells x faces) is +1 for the first cell and
-1 for the second, so ``S @ F`` is the net outflow of face fluxes ``F``.

Boundary kinds: ``wall`` faces carry a prescribed velocity (no slip: zero) and
zero pressure gradient; ``open`` faces carry a prescribed pressure and zero
normal velocity gradient.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import fipy

__all__ = ["Affine", "FaceOperators", "constrain_faces", "term_matrix", "tvd_correction",
           "van_leer"]


@dataclass
class Affine:
    """The affine map ``x -> M @ x + c``."""

    M: sp.csr_matrix
    c: np.ndarray

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.M @ x + self.c


def constrain_faces(var, values: np.ndarray, fixed: np.ndarray, zero_gradient: np.ndarray) -> None:
    """FiPy constraints of a cell variable: ``var = values`` on the ``fixed`` faces and a
    zero normal gradient on the ``zero_gradient`` faces (boolean face masks)."""
    mesh = var.mesh
    if np.any(fixed):
        var.constrain(fipy.FaceVariable(mesh=mesh, value=values),
                      where=fipy.FaceVariable(mesh=mesh, value=fixed) > 0.5)
    if np.any(zero_gradient):
        var.faceGrad.constrain(0.0, where=fipy.FaceVariable(mesh=mesh, value=zero_gradient) > 0.5)


def term_matrix(term, var, dt=None):
    """FiPy's discretisation of ``term == 0`` for ``var`` as (CSR copy, rhs).

    The term's value is ``matrix @ var - rhs`` (FiPy's sign convention:
    diffusion negative-definite, convection outflow on the diagonal).
    """
    solver = term._prepareLinearSystem(var, None, (), dt)
    matrix = solver.matrix.matrix.tocsr(copy=True)
    rhs = np.array(solver.RHSvector, dtype=float).copy()
    return matrix, rhs


class FaceOperators:
    """Sparse face and cell operators of one mesh with fixed boundary kinds.

    Parameters
    ----------
    mesh : FiPy 2-D mesh (orthogonal, axis-aligned faces).
    walls, open_ : boolean face masks; every exterior face must be in one.
    """

    def __init__(self, mesh, walls, open_):
        self.mesh = mesh
        ids = np.asarray(mesh.faceCellIDs.filled(-1))
        exterior = np.asarray(mesh.exteriorFaces, dtype=bool)
        self.id0 = ids[0]
        self.id1 = np.where(exterior, -1, ids[1])
        self.nf = ids.shape[1]
        self.nc = int(mesh.numberOfCells)
        self.normals = np.asarray(mesh.faceNormals, dtype=float)
        self.areas = np.asarray(mesh._faceAreas, dtype=float)
        self.dist = np.asarray(mesh._cellDistances, dtype=float)
        self.volumes = np.asarray(mesh.cellVolumes, dtype=float)
        self.interior = ~exterior
        self.wall = np.asarray(walls, dtype=bool) & exterior
        self.open = np.asarray(open_, dtype=bool) & exterior
        if np.any(exterior & ~(self.wall | self.open)):
            raise ValueError("every exterior face must be a wall or open face")
        f = np.arange(self.nf)
        fi = f[self.interior]
        #: ids of the interior faces
        self.interior_faces = fi
        # S: +1 first cell, -1 second cell.
        rows = np.concatenate([self.id0, self.id1[fi]])
        cols = np.concatenate([f, fi])
        vals = np.concatenate([np.ones(self.nf), -np.ones(fi.size)])
        self.S = sp.csr_matrix((vals, (rows, cols)), shape=(self.nc, self.nf))
        # Interior average and first-cell pick (faces x cells).
        self.average = self._face_matrix(0.5 * self.interior, 0.5 * self.interior)
        self.first = sp.csr_matrix((np.ones(self.nf), (f, self.id0)),
                                   shape=(self.nf, self.nc))
        #: face values of a cell field (faces x cells): the average inside, the cell's
        #: own value on the boundary (``interpolate_cell_field`` as a matrix)
        self.cell_to_face = (self.average + self._mask(~self.interior) @ self.first).tocsr()
        self.difference = self._face_matrix(-1.0 / self.dist * self.interior,
                                            1.0 / self.dist * self.interior)
        #: (1/V) sum_f n_k A_f per cell: 1/r along the radius of a cylindrical mesh, 0 plane
        self.area_moment = [self.S @ (self.areas * self.normals[k]) / self.volumes
                            for k in (0, 1)]

    def _face_matrix(self, w0, w1):
        fi = self.interior_faces
        rows = np.concatenate([np.arange(self.nf), fi])
        cols = np.concatenate([self.id0, self.id1[fi]])
        vals = np.concatenate([w0, w1[fi]])
        return sp.csr_matrix((vals, (rows, cols)), shape=(self.nf, self.nc))

    def _mask(self, m) -> sp.dia_matrix:
        return sp.diags(np.asarray(m, dtype=float))

    # -- face values -----------------------------------------------------
    def velocity_face_value(self, wall_value: np.ndarray) -> Affine:
        """Velocity component on faces: average inside, cell value on open
        faces (zero gradient), the prescribed value on walls."""
        M = self.average + self._mask(self.open) @ self.first
        return Affine(M.tocsr(), np.where(self.wall, wall_value, 0.0))

    def pressure_face_value(self, open_value: np.ndarray, extrapolate: bool = True) -> Affine:
        """Pressure on faces: average inside, the prescribed value on open
        faces, and on walls the linear extrapolation ``1.5 p_P - 0.5 p_Q`` along
        the wall normal (Q: the cell behind P), or ``p_P`` where P has no cell
        behind it or ``extrapolate`` is False (FiPy's zero-gradient faceValue,
        first order where dp/dn != 0 on the wall)."""
        M = self.average + self._mask(self.wall) @ self.first
        if extrapolate:
            f, Q = self.wall_faces_and_cells_behind()
            ok = Q >= 0
            P = self.id0[f[ok]]
            E = sp.csr_matrix((np.concatenate([0.5 * np.ones(ok.sum()), -0.5 * np.ones(ok.sum())]),
                               (np.concatenate([f[ok], f[ok]]), np.concatenate([P, Q[ok]]))),
                              shape=(self.nf, self.nc))
            M = M + E
        return Affine(M.tocsr(), np.where(self.open, open_value, 0.0))

    def wall_faces_and_cells_behind(self):
        """Wall faces f and, for each, the cell Q across the face of its cell P
        opposite to f (-1 where that face is on the boundary)."""
        mesh = self.mesh
        f = np.flatnonzero(self.wall)
        P = self.id0[f]
        fc = np.asarray(mesh.faceCenters)
        cc = np.asarray(mesh.cellCenters)
        cand = np.asarray(mesh.cellFaceIDs)[:, P]
        target = 2 * cc[:, P] - fc[:, f]
        dist = np.linalg.norm(fc[:, cand] - target[:, None, :], axis=0)
        opposite = cand[np.argmin(dist, axis=0), np.arange(f.size)]
        other = np.where(self.id0[opposite] == P, self.id1[opposite], self.id0[opposite])
        return f, np.where(self.interior[opposite], other, -1)

    # -- normal gradients ------------------------------------------------
    def _dirichlet_normal_gradient(self, on, value) -> Affine:
        inv = np.where(on, 1.0 / self.dist, 0.0)
        M = self.difference - sp.diags(inv) @ self.first
        return Affine(M.tocsr(), inv * np.where(on, value, 0.0))

    def velocity_normal_gradient(self, wall_value: np.ndarray) -> Affine:
        """d(u)/dn on faces: zero on open faces, one-sided on walls."""
        return self._dirichlet_normal_gradient(self.wall, wall_value)

    def pressure_normal_gradient(self, open_value: np.ndarray) -> Affine:
        """d(p)/dn on faces: zero on walls, one-sided on open faces (FiPy's
        faceGrad at a value-constrained face)."""
        return self._dirichlet_normal_gradient(self.open, open_value)

    # -- cell gradients --------------------------------------------------
    def gauss_gradient(self, face_value: Affine, axis: int) -> Affine:
        """The Gauss sum (1/V) sum_f phi_f n_axis A_f: on a cylindrical mesh its radial
        component is (1/r) d(r phi)/dr (the divergence form), not d phi/dr."""
        W = sp.diags(1.0 / self.volumes) @ self.S @ sp.diags(self.areas * self.normals[axis])
        return Affine((W @ face_value.M).tocsr(), W @ face_value.c)

    def cell_gradient(self, face_value: Affine, axis: int) -> Affine:
        """Gradient component: the Gauss sum less phi_P (1/V) sum_f n_axis A_f, which is
        phi_P / r along the radius of a cylindrical mesh and exactly 0 on a plane one
        (there the Gauss sum is returned as it is)."""
        g = self.gauss_gradient(face_value, axis)
        moment = self.area_moment[axis]
        if not moment.any():
            return g
        return Affine((g.M - sp.diags(moment)).tocsr(), g.c)

    def face_gradient(self, face_value: Affine, normal_gradient: Affine,
                      axis: int) -> Affine:
        """Gradient component on faces: the normal difference where the face
        normal is along ``axis``, else the Gauss cell gradient averaged over
        the two cells (the adjacent cell's on the boundary)."""
        n = self.normals[axis]
        along = n * n
        g = self.cell_gradient(face_value, axis)
        T = self.cell_to_face
        tang = sp.diags(1.0 - along)
        M = sp.diags(n) @ normal_gradient.M + tang @ T @ g.M
        c = n * normal_gradient.c + tang @ (T @ g.c)
        return Affine(M.tocsr(), c)

    def upwind_face_values(self, phi: np.ndarray, flux: np.ndarray,
                           inflow: np.ndarray | None = None) -> np.ndarray:
        """Upwind face value of a cell field as FiPy's upwind term uses it: the
        upstream cell's value (the cell's own on open faces), zero weight on
        walls; ``inflow`` (per face) replaces it on faces where ``flux < 0``
        and ``inflow`` is not NaN (a prescribed inflow value)."""
        id1 = np.where(self.id1 >= 0, self.id1, self.id0)
        up = np.where(flux >= 0, phi[self.id0], phi[id1])
        if inflow is not None:
            up = np.where((flux < 0) & ~np.isnan(inflow), inflow, up)
        return np.where(self.wall, 0.0, up)

    def interpolate_cell_field(self, values: np.ndarray) -> np.ndarray:
        """Face values of a cell field: average inside, cell value outside."""
        return self.average @ values + np.where(self.interior, 0.0, values[self.id0])


def van_leer(r: np.ndarray) -> np.ndarray:
    """The van Leer limiter ``(r + |r|) / (1 + |r|)``."""
    return (r + np.abs(r)) / (1.0 + np.abs(r))


def tvd_correction(ops: FaceOperators, centres: np.ndarray, phi: np.ndarray, flux: np.ndarray,
                   boundary_value: np.ndarray) -> np.ndarray:
    """Per-volume source ``-(1/V) sum_f F_f (phi_f^TVD - phi_f^upwind)`` on interior faces.

    A van Leer limited deferred correction of an upwind convection term
    (second order where phi is smooth, bounded at jumps).  The cell gradient
    takes ``boundary_value`` on the boundary faces where it is not NaN (a
    prescribed inflow value) and the cell value elsewhere on the boundary.
    """
    fi = ops.interior_faces
    i0, i1 = ops.id0[fi], ops.id1[fi]
    F = flux[fi]
    up = np.where(F >= 0, i0, i1)
    down = np.where(F >= 0, i1, i0)
    face = ops.interpolate_cell_field(phi)
    face = np.where(np.isnan(boundary_value), face, boundary_value)
    grad = np.array([(ops.S @ (face * ops.areas * ops.normals[k])) / ops.volumes
                     - phi * ops.area_moment[k] for k in (0, 1)])
    d = centres[:, down] - centres[:, up]
    jump = phi[down] - phi[up]
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(np.abs(jump) > 1e-300, 2.0 * (grad[:, up] * d).sum(0) / jump - 1.0, 0.0)
    face_tvd = 0.5 * van_leer(r) * jump
    net = np.zeros_like(phi)
    np.add.at(net, i0, F * face_tvd)
    np.add.at(net, i1, -F * face_tvd)
    return -net / ops.volumes
