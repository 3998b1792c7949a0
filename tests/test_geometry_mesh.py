"""Geometry validation and the masked grid: exact counts derived by hand.

For the paper's funnel (L = 0.5, L0 = 0.2, H1 = 0.7, 45 degrees) at n cells per
unit length, funnel row j (0 <= j < 0.3 n) keeps the cells with
|x_c| < L0 + y_c, i.e. 0.2 n + j cells per half; so

    cells  = sum_j (0.4 n + 2 j) + 0.7 n * n = 0.91 n^2 - 0.3 n
    walls  = 2 * 0.7 n (straight sides) + 4 * 0.3 n (stair risers and treads) = 2.6 n
    inlet  = n,  outlet = 0.4 n.
"""

import numpy as np
import pytest

from fipymodel import Funnel, GeometryError, build_grid


@pytest.mark.parametrize("n", [10, 20, 50])
def test_funnel_counts(n):
    grid = build_grid(Funnel(), n)
    assert grid.number_of_cells == round(0.91 * n * n - 0.3 * n)
    assert grid.face_count(grid.inlet) == n
    assert grid.face_count(grid.outlet) == round(0.4 * n)
    assert grid.face_count(grid.walls) == round(2.6 * n)


def test_outlet_width_is_exactly_2L0():
    grid = build_grid(Funnel(), 50)
    mesh = grid.mesh
    outlet = np.asarray(grid.outlet)
    width = np.asarray(mesh._faceAreas)[outlet].sum()
    assert width == pytest.approx(0.4, abs=1e-12)
    xs = np.asarray(mesh.faceCenters[0])[outlet]
    assert xs.min() == pytest.approx(-0.2 + 0.01) and xs.max() == pytest.approx(0.2 - 0.01)


def test_mask_is_mirror_symmetric():
    for n in (25, 40, 200):
        grid = build_grid(Funnel(), n)
        assert np.array_equal(grid.mask, grid.mask[:, ::-1])


def test_channel_counts_and_cell_order():
    grid = build_grid(Funnel.channel(), 8)
    assert grid.number_of_cells == 64
    assert grid.face_count(grid.walls) == 16 and grid.face_count(grid.outlet) == 8
    x = np.asarray(grid.mesh.cellCenters[0]).reshape(8, 8)
    assert np.allclose(x[0], grid.x)          # x runs fastest


def test_user_mask():
    circle = lambda x, y: (x ** 2 + (y - 0.5) ** 2) < 0.3 ** 2
    grid = build_grid(Funnel.channel(), 20, inside=circle)
    assert grid.face_count(grid.inlet) == 0 and grid.face_count(grid.outlet) == 0
    assert 0.8 * np.pi * 0.09 * 400 < grid.number_of_cells < 1.2 * np.pi * 0.09 * 400


def test_wall_angle():
    assert Funnel().angle_deg == pytest.approx(45.0)
    f = Funnel.from_angle(80.0, L0=0.4)
    assert f.angle_deg == pytest.approx(80.0)


@pytest.mark.parametrize("kwargs, words", [
    (dict(L0=0.2, H1=1.0), "does not close"),
    (dict(L0=0.6), "L0=0.6"),
    (dict(L0=0.0), "L0=0.0"),
    (dict(H1=1.5), "H1=1.5"),
    (dict(L0=float("nan")), "finite"),
])
def test_bad_geometry(kwargs, words):
    with pytest.raises(GeometryError, match=words):
        Funnel(**kwargs)


def test_grid_too_coarse_for_outlet():
    with pytest.raises(GeometryError, match="at least 4"):
        build_grid(Funnel(), 8)
    build_grid(Funnel(), 10)


def test_grid_must_fit_rectangle():
    with pytest.raises(GeometryError, match="whole number"):
        build_grid(Funnel(L=0.55, L0=0.2), 15)
