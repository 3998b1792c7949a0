"""The hand-built face operators agree with FiPy's own discretisation.

This pins the FiPy private mesh attributes fvops.py reads (``_faceAreas``,
``_cellDistances``, ``faceCellIDs`` orientation) against FiPy's public
``grad`` and ``DiffusionTerm``.
"""

import numpy as np
import pytest
import fipy

from fipymodel import Funnel, build_grid
from fipymodel.fv.operators import FaceOperators, term_matrix


@pytest.fixture(scope="module")
def setup():
    grid = build_grid(Funnel(), 20)
    mesh = grid.mesh
    open_ = np.asarray(grid.inlet) | np.asarray(grid.outlet)
    ops = FaceOperators(mesh, np.asarray(grid.walls), open_)
    return grid, mesh, ops, open_


def test_normals_point_out_of_first_cell(setup):
    grid, mesh, ops, _ = setup
    d = np.asarray(mesh.faceCenters) - np.asarray(mesh.cellCenters)[:, ops.id0]
    assert np.all((d * ops.normals).sum(0) > 0)
    assert np.allclose(ops.areas, grid.h)
    assert np.allclose(ops.dist[ops.interior], grid.h)
    assert np.allclose(ops.dist[~ops.interior], grid.h / 2)


def test_gauss_gradient_matches_fipy(setup):
    grid, mesh, ops, open_ = setup
    rng = np.random.default_rng(1)
    pb = rng.normal(size=ops.nf)
    p = fipy.CellVariable(mesh=mesh, value=rng.normal(size=ops.nc))
    p.constrain(fipy.FaceVariable(mesh=mesh, value=pb), where=fipy.FaceVariable(mesh=mesh, value=open_) > 0.5)
    face = ops.pressure_face_value(pb, extrapolate=False)
    assert np.allclose(face(p.value), p.faceValue.value, atol=1e-13)
    for k in (0, 1):
        assert np.allclose(ops.cell_gradient(face, k)(p.value), p.grad.value[k], atol=1e-11)


def test_wall_pressure_extrapolation_is_exact_for_linear_fields(setup):
    grid, mesh, ops, open_ = setup
    x, y = (np.asarray(c) for c in mesh.cellCenters)
    fx, fy = (np.asarray(c) for c in mesh.faceCenters)
    p, pb = 0.4 * x - 1.3 * y + 2.0, 0.4 * fx - 1.3 * fy + 2.0
    face = ops.pressure_face_value(pb)
    f, Q = ops.wall_faces_and_cells_behind()
    assert np.all(Q >= 0)                     # every wall cell has a cell behind it here
    assert np.allclose(face(p), pb, atol=1e-12)
    for k, exact in ((0, 0.4), (1, -1.3)):
        assert np.allclose(ops.cell_gradient(face, k)(p), exact, atol=1e-11)


def test_velocity_laplacian_matches_fipy_diffusion_term(setup):
    grid, mesh, ops, open_ = setup
    rng = np.random.default_rng(2)
    ub = rng.normal(size=ops.nf)
    eta_f = rng.uniform(0.5, 2.0, size=ops.nf)
    u = fipy.CellVariable(mesh=mesh)
    u.constrain(fipy.FaceVariable(mesh=mesh, value=ub), where=grid.walls)
    u.faceGrad.constrain(0.0, where=fipy.FaceVariable(mesh=mesh, value=open_) > 0.5)
    L, b = term_matrix(fipy.DiffusionTerm(coeff=fipy.FaceVariable(mesh=mesh, value=eta_f)), u)
    ng = ops.velocity_normal_gradient(ub)
    mine = ops.S @ ((eta_f * ops.areas)[:, None] * ng.M.toarray())
    assert np.allclose(L.toarray(), mine, atol=1e-13)
    assert np.allclose(-b, ops.S @ (eta_f * ops.areas * ng.c), atol=1e-13)


def test_face_gradient_of_linear_field_is_exact_inside(setup):
    grid, mesh, ops, open_ = setup
    x, y = (np.asarray(c) for c in mesh.cellCenters)
    fx, fy = (np.asarray(c) for c in mesh.faceCenters)
    u = 0.3 * x - 0.7 * y
    ub = 0.3 * fx - 0.7 * fy
    face = ops.velocity_face_value(ub)
    ng = ops.velocity_normal_gradient(ub)
    # interior faces whose both cells have only interior faces: exact
    deep = np.ones(ops.nc, bool)
    deep[ops.id0[~ops.interior]] = False
    deep_faces = ops.interior & deep[ops.id0] & deep[np.maximum(ops.id1, 0)]
    for axis, exact in ((0, 0.3), (1, -0.7)):
        g = ops.face_gradient(face, ng, axis)(u)
        assert np.allclose(g[deep_faces], exact, atol=1e-12)
