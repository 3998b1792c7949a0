"""Shapes: wall_angle instead of H1, polygons, their errors, alpha g = H/H1, the outline.

The funnel's polygon must give the funnel's mask bit for bit (docs/model.md
section 3: centres on a slanted wall are excluded on both sides alike), so
its fields equal the funnel's to rounding (1e-12 relative: the same matrices
in the same order).
"""

import json
import math
import re
import warnings

import numpy as np
import pytest

import fipymodel as fm
from fipymodel.geometry.gridcheck import InexactGridWarning, MIN_OUTLET_CELLS, nearest_good_n
from fipymodel.geometry.mesh import build_grid
from fipymodel.geometry.polygon import Polygon
from fipymodel.geometry.shapes import SCALING_TOLERANCE, Funnel, ScalingWarning
from fipymodel.output import plotting
from fipymodel.scenes.parameters import PARAMETERS, parse_value

PAPER = Funnel()
L, H, L0, H2 = PAPER.L, PAPER.H, PAPER.L0, PAPER.H2
#: the built-in funnel as a polygon (docs/model.md section 3)
FUNNEL_POLYGON = [[-L, H], [L, H], [L, H2], [L0, 0], [-L0, 0], [-L, H2]]
#: one slanted wall (45 degrees, left), one vertical wall (right, full height); straight part 0.7
ONE_SLANTED = [[-0.5, 1.0], [0.5, 1.0], [0.5, 0.0], [-0.2, 0.0], [-0.5, 0.3]]
#: H1 of 30 degree walls from L = 0.5 to L0 = 0.2
H1_30 = 1.0 - 0.3 * math.tan(math.radians(30.0))
FIELDS = ("vx", "vy", "p", "J")


def max_relative_difference(a, b, names=FIELDS) -> float:
    return max(float(np.nanmax(np.abs(a[k].values - b[k].values)) / np.nanmax(np.abs(a[k].values)))
               for k in names)


@pytest.fixture(scope="module")
def paper30():
    return fm.solve(fm.scene("paper", n=30))


@pytest.fixture(scope="module")
def one_slanted():
    with warnings.catch_warnings():
        warnings.simplefilter("error", ScalingWarning)        # its straight part is 0.7
        # residuals 1e-10, so the mass balance is asserted below the solver's own stop:
        # at the default 1e-8 the last Newton iterate's balance is luck (5e-10 or 3.5e-9
        # depending on the path: the fluxes' eta Jacobian changed it)
        return fm.solve(fm.scene("paper", n=30, shape=ONE_SLANTED, tolerance=1e-10))


# -- the funnel's polygon ------------------------------------------------------------

@pytest.mark.parametrize("n", [20, 30, 50, 100])
def test_the_funnel_polygon_has_the_funnel_mask_and_faces(n):
    funnel, polygon = build_grid(PAPER, n), build_grid(Polygon(FUNNEL_POLYGON), n)
    assert np.array_equal(funnel.mask, polygon.mask)
    for faces in ("inlet", "outlet", "walls"):
        assert funnel.face_count(getattr(funnel, faces)) == polygon.face_count(
            getattr(polygon, faces)), faces
    scene = fm.scene("paper", n=n, shape=FUNNEL_POLYGON)
    assert isinstance(scene.section, Polygon)
    assert np.array_equal(build_grid(scene.section, n).mask, funnel.mask)


def test_the_funnel_polygon_also_matches_at_an_n_with_centres_on_the_corner_row():
    """n = 25 puts a row of centres at y = H2 (the polygon's vertex height)."""
    assert np.array_equal(build_grid(PAPER, 25).mask, build_grid(Polygon(FUNNEL_POLYGON), 25).mask)


def test_the_funnel_polygon_gives_the_funnel_fields(paper30):
    ds = fm.solve(fm.scene("paper", n=30, shape=FUNNEL_POLYGON))
    assert ds.attrs["converged"] == 1
    assert max_relative_difference(paper30, ds) <= 1e-12
    assert ds.attrs["outlet_width_represented"] == pytest.approx(0.4, abs=1e-12)
    assert ds.attrs["grid_note"].startswith("polygon: outlet represented 0.4 wide against 0.4")
    assert json.loads(ds.attrs["shape"]) == [[float(x), float(y)] for x, y in FUNNEL_POLYGON]
    assert paper30.attrs["shape"] == "none"


# -- wall_angle ----------------------------------------------------------------------

def test_wall_angle_45_is_the_default_funnel():
    with warnings.catch_warnings():
        warnings.simplefilter("error")                      # no scaling or grid warning
        scene = fm.scene("paper", wall_angle=45)
    assert scene.H1 == 0.7                                  # exactly the table's H1
    assert scene.replace(wall_angle=None) == fm.scene("paper")
    assert np.array_equal(build_grid(scene.section, 50).mask, build_grid(PAPER, 50).mask)


@pytest.mark.filterwarnings("ignore::fipymodel.geometry.gridcheck.InexactGridWarning")
def test_wall_angle_30_equals_the_equivalent_H1():
    with pytest.warns(ScalingWarning), pytest.warns(InexactGridWarning):
        angled = fm.scene("funnel-newtonian", n=30, wall_angle=30)
    assert angled.H1 == pytest.approx(H1_30, rel=1e-12)
    with pytest.warns(InexactGridWarning):                  # H1 given directly: no scaling check
        direct = fm.scene("funnel-newtonian", n=30, H1=angled.H1)
        unrounded = fm.scene("funnel-newtonian", n=30, H1=H1_30)
    assert angled.replace(wall_angle=None) == direct
    assert angled.section == direct.section
    assert angled.section.angle_deg == pytest.approx(30.0, rel=1e-12)
    for n in (20, 30):
        assert np.array_equal(build_grid(angled.section, n).mask,
                              build_grid(unrounded.section, n).mask)
    a, b = fm.solve(angled), fm.solve(unrounded)
    assert a.attrs["H1"] == pytest.approx(H1_30, rel=1e-12) and a.attrs["wall_angle"] == 30.0
    assert max_relative_difference(a, b, ("vx", "vy", "p")) <= 1e-12


@pytest.mark.filterwarnings("ignore::fipymodel.geometry.gridcheck.InexactGridWarning")
def test_wall_angle_and_an_agreeing_H1_are_accepted_a_disagreeing_one_is_refused():
    with pytest.warns(ScalingWarning):
        fm.scene("paper", n=30, wall_angle=30, H1=H1_30, allow_inexact_grid=True)
    with pytest.raises(fm.ParameterError) as err:
        fm.scene("paper", n=30, wall_angle=30, H1=0.8)
    assert "H1=0.8 disagrees with wall_angle=30.0, which gives H1=0.826794919" in str(err.value)


def test_a_wall_angle_whose_funnel_does_not_fit_names_the_largest_angle():
    largest = math.degrees(math.atan2(1.0, 0.3))            # 73.30 degrees: H2 = H
    with pytest.raises(fm.ParameterError) as err:
        fm.scene("paper", wall_angle=80)
    assert "wall_angle=80.0" in str(err.value)
    assert f"allowed: wall_angle < {largest:.4f} degrees" in str(err.value)
    with pytest.raises(fm.ParameterError, match=re.escape("wall_angle=30.0 needs a funnel, but "
                                                          "L0=0.5 = L=0.5")):
        fm.scene("channel", wall_angle=30)
    with pytest.raises(fm.ParameterError, match=re.escape("parameter wall_angle=90.0 must lie "
                                                          "in (0, 90)")):
        fm.scene("paper", wall_angle=90)


@pytest.mark.filterwarnings("ignore::fipymodel.geometry.shapes.ScalingWarning")
@pytest.mark.filterwarnings("ignore::fipymodel.geometry.gridcheck.InexactGridWarning")
@pytest.mark.parametrize("angle", [10.0, 25.0, 35.0, 55.0, 65.0, 72.0])
def test_the_grid_check_works_for_any_angle(angle):
    """n = 30, or the nearest good n the refusal names, makes a scene."""
    try:
        scene = fm.scene("paper", n=30, wall_angle=angle)
    except fm.GeometryError as err:
        good = [int(m) for m in re.findall(r"n=(\d+)", str(err).split("Nearest good n:")[1])]
        assert good and good == [m for m in nearest_good_n(Funnel.from_angle(angle), 30) if m]
        scene = fm.scene("paper", n=good[-1], wall_angle=angle)
    assert scene.section.angle_deg == pytest.approx(angle, rel=1e-10)
    assert build_grid(scene.section, scene.n).mask.any()


# -- a polygon that is not the funnel ------------------------------------------------

def test_a_polygon_with_one_slanted_wall_runs_and_balances_its_mass(one_slanted):
    ds = one_slanted
    assert ds.attrs["converged"] == 1
    assert ds.attrs["mass_balance_error"] <= 1e-9
    assert ds.attrs["outlet_width_represented"] == pytest.approx(0.7, abs=1e-12)
    assert ds.attrs["channel_width_represented"] == pytest.approx(1.0, abs=1e-12)
    mask = ds["mask"].values == 1
    assert mask[:, -1].all()                                 # the vertical wall: every row
    assert not np.array_equal(mask, mask[:, ::-1])
    # the 45 degree stairs cut 9 - j cells from row j (centre x <= -0.2 - y: i + j + 1 <= 9)
    assert mask.sum() == 900 - sum(9 - j for j in range(9))


def test_the_plot_draws_the_polygon_outline(one_slanted):
    ax = plotting.draw_geometry(one_slanted)
    outline = next(line for line in ax.lines if line.get_label() == "geometry")
    points = np.column_stack([outline.get_xdata(), outline.get_ydata()])
    assert np.allclose(points, ONE_SLANTED + ONE_SLANTED[:1], atol=1e-12)


def test_polygon_straight_part_and_outlet():
    assert Polygon(ONE_SLANTED).H1 == pytest.approx(0.7, abs=1e-15)
    assert Polygon(ONE_SLANTED).outlet_width == pytest.approx(0.7)
    assert Polygon(FUNNEL_POLYGON[::-1]).H1 == Polygon(FUNNEL_POLYGON).H1 == 1.0 - H2
    assert Polygon([[-0.5, 1], [0.5, 1], [0.2, 0], [-0.2, 0]]).H1 is None   # no vertical wall
    # a vertical wall of two collinear edges counts as one
    assert Polygon([[-0.5, 1], [0.5, 1], [0.5, 0.6], [0.5, 0.4], [0.2, 0], [-0.2, 0],
                    [-0.5, 0.4]]).H1 == pytest.approx(0.6)


# -- errors name the offending vertex, edges or value ---------------------------------

@pytest.mark.parametrize("shape, words", [
    ([[-0.5, 1], [0.5, 1], [0.6, 0.2], [0.2, 0], [-0.2, 0]],
     "shape vertex 2 (0.6, 0.2) lies outside the rectangle [-L, L] x [0, H] = [-0.5, 0.5] x [0, 1]"),
    ([[-0.5, 1], [0.5, 1], [-0.2, 0], [0.2, 0]],
     "shape edges 1 (0.5, 1.0)-(-0.2, 0.0) and 3 (0.2, 0.0)-(-0.5, 1.0) cross or touch"),
    ([[-0.5, 1], [0.5, 1], [0.2, 0], [0.0, 0.5], [-0.2, 0], [0.0, 0.5]],
     "shape edges 2 (0.2, 0.0)-(0.0, 0.5) and 4 (-0.2, 0.0)-(0.0, 0.5) cross or touch"),
    ([[-0.5, 1], [0.5, 1], [0.5, 0.0], [0.5, 0.5], [-0.2, 0]],
     "shape edges 1 (0.5, 1.0)-(0.5, 0.0) and 2 (0.5, 0.0)-(0.5, 0.5) overlap (the outline "
     "folds back at vertex 2)"),
    ([[-0.5, 0.9], [0.5, 0.9], [0.2, 0], [-0.2, 0]],
     "shape has no inlet: no edge lies on the top y = H=1.0"),
    ([[-0.5, 1], [0.5, 1], [0.0, 0.0]],
     "shape has no outlet: no edge lies on the bottom y = 0 (vertices on it: [2])"),
    ([[-0.5, 1], [0.5, 1], [0.2, 0], [-0.2, 0], [-0.5, 1]],
     "shape vertices 4 and 0 are the same point (-0.5, 1.0)"),
    ([[-0.5, 1], [0.5, 1]], "shape has 2 vertices; a polygon needs at least 3"),
])
def test_a_bad_polygon_is_refused_naming_the_problem(shape, words):
    with pytest.raises(fm.GeometryError) as err:
        fm.scene("paper", n=30, shape=shape)
    assert words in str(err.value)


def test_an_outlet_under_four_cells_is_refused_with_its_width_and_h():
    narrow = [[-0.5, 1], [0.5, 1], [0.05, 0], [-0.05, 0]]           # 0.1 wide: 3 cells at n = 30
    with pytest.raises(fm.GeometryError) as err:
        fm.scene("paper", n=30, shape=narrow)
    assert (f"grid n=30 (h=0.03333) resolves the shape's outlet (bottom edge 2, width 0.1) with "
            f"3 cells; at least {MIN_OUTLET_CELLS} are needed") in str(err.value)
    fm.scene("paper", n=40, shape=narrow)                           # 4 cells


@pytest.mark.parametrize("value, words", [
    ([[-0.5, 1], [0.5]], "parameter shape vertex 1 = [0.5] must be a pair [x, y] of finite numbers"),
    ([[-0.5, 1], [0.5, float("nan")], [0, 0]], "parameter shape vertex 1 = [0.5, nan] must be"),
    ("x", "parameter shape='x' must be a list of [x, y] pairs of finite numbers"),
])
def test_a_shape_that_is_not_a_list_of_pairs_is_refused(value, words):
    with pytest.raises(fm.ParameterError) as err:
        fm.scene("paper", shape=value)
    assert words in str(err.value)


def test_a_shape_with_a_disagreeing_L0_H1_wall_angle_or_mask_is_refused():
    with pytest.raises(fm.ParameterError, match=re.escape(
            "L0=0.3 disagrees with shape, which gives L0=0.35")):
        fm.scene("paper", n=30, shape=ONE_SLANTED, L0=0.3)
    with pytest.raises(fm.ParameterError, match=re.escape(
            "H1=0.8 disagrees with shape, which has no H1")):
        fm.scene("paper", n=30, shape=[[-0.5, 1], [0.5, 1], [0.2, 0], [-0.2, 0]], H1=0.8)
    with pytest.raises(fm.ParameterError, match="wall_angle and shape both describe the shape"):
        fm.scene("paper", n=30, shape=ONE_SLANTED, wall_angle=45)
    with pytest.raises(fm.ParameterError, match="shape and mask both describe the shape"):
        fm.scene("paper", n=30, shape=ONE_SLANTED, mask=lambda x, y: x < 0)
    fm.scene("paper", n=30, shape=ONE_SLANTED, L0=0.35, H1=0.7)     # agreeing values


# -- alpha g = H / H1 --------------------------------------------------------------------

@pytest.mark.filterwarnings("ignore::fipymodel.geometry.gridcheck.InexactGridWarning")
def test_a_shape_that_changes_H1_warns_when_alpha_g_is_not_H_over_H1():
    with pytest.warns(ScalingWarning) as record:
        fm.scene("paper", n=30, wall_angle=30, allow_inexact_grid=True)
    text = str(record[0].message)
    for words in ("wall_angle=30.0 sets H1=0.826795", "alpha=1.575", "g=0.907",
                  "alpha*g=1.42853", "H/H1=1/0.826795=1.20949", "+18.1 %"):
        assert words in text, words
    straight_half = [[-0.5, 1], [0.5, 1], [0.5, 0.5], [0.2, 0], [-0.2, 0], [-0.5, 0.5]]
    with pytest.warns(ScalingWarning, match=re.escape("shape sets H1=0.5")):
        fm.scene("paper", n=30, shape=straight_half)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ScalingWarning)
        fm.scene("paper", n=30, wall_angle=30, g=1.0 / (H1_30 * 1.575))   # consistent
        fm.scene("paper", n=30, shape=[[-0.5, 1], [0.5, 1], [0.2, 0], [-0.2, 0]])  # no H1
        fm.scene("paper", n=30, shape=FUNNEL_POLYGON)
        fm.scene("paper", n=30)
    # the paper's own set is within the tolerance (its digits), which is what makes it pass
    assert abs(1.575 * 0.907 * 0.7 - 1.0) < SCALING_TOLERANCE


# -- the parameters ---------------------------------------------------------------------

def test_shape_and_wall_angle_are_optional_table_entries():
    for name in ("wall_angle", "shape"):
        p = PARAMETERS[name]
        assert p.optional and p.default is None and p.used_by == "geometry"
        assert parse_value(name, "none") is None
    assert parse_value("wall_angle", "30") == 30.0
    assert parse_value("shape", json.dumps(ONE_SLANTED)) == tuple(map(tuple, ONE_SLANTED))
    with pytest.raises(fm.ParameterError, match=r"parameter shape='\[\[0, 1\],' must be .* "
                                                r"\(Expecting value at character 8\)"):
        parse_value("shape", "[[0, 1],")
    scene = fm.scene("paper", n=30, shape=np.array(ONE_SLANTED))
    assert scene.shape == tuple(map(tuple, ONE_SLANTED)) and hash(scene) == hash(
        fm.scene("paper", n=30, shape=ONE_SLANTED))


def test_a_scene_file_sets_a_polygon_and_a_wall_angle():
    text = 'base = "paper"\nn = 30\nshape = ' + json.dumps(ONE_SLANTED) + "\n"
    scene = fm.scene_from_toml(text=text)
    assert scene.section == Polygon(ONE_SLANTED)
    with pytest.warns(ScalingWarning):
        angled = fm.scene_from_toml(text='base = "paper"\nn = 30\nwall_angle = 60\n')
    assert angled.H1 == pytest.approx(1 - 0.3 * math.tan(math.radians(60)), rel=1e-12)
    for written in (scene, angled):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ScalingWarning)
            assert fm.scene_from_toml(text=fm.scene_to_toml(written)) == written


def test_a_polygon_result_reruns_from_its_attributes(one_slanted):
    assert fm.scene_from_attrs(one_slanted.attrs) == fm.scene("paper", n=30, shape=ONE_SLANTED,
                                                              tolerance=1e-10)
