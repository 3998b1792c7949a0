"""A grid n must represent the funnel: refused with the nearest good n, or reported.

Counts by hand for the paper funnel (L = 0.5, L0 = 0.2, 45 degrees): the
bottom row keeps the cells with |x_c| < L0 + h/2.  At n = 23 (h = 1/23, cell
centres at x = k h) that is |k| <= 5: 11 cells, 11/23 = 0.478 instead of 0.4;
at n = 25 (centres at (k + 1/2) h) 11 cells again, 0.44; at n = 50, 20 cells, 0.4.
Walls at 30 degrees keep one more cell beyond each corner at every n
(the centre L0 + h/2 lies below the wall, which is at L0 + (h/2) cot 30 there):
2 L0 + 2 h, 0.44 at n = 50.
"""

import warnings

import numpy as np
import pytest

import fipymodel as fm
from fipymodel.geometry.gridcheck import (InexactGridWarning, check_grid, is_good_n, nearest_good_n,
                                 represent)
from fipymodel.solvers.sequencing import coarse_levels

FLAT30 = fm.Funnel.from_angle(30.0)


@pytest.mark.parametrize("n, width", [(23, 11 / 23), (25, 0.44), (50, 0.4), (20, 0.4)])
def test_represented_outlet_of_the_paper_funnel(n, width):
    assert represent(fm.Funnel(), n).outlet_width == pytest.approx(width, abs=1e-12)
    assert represent(fm.Funnel(), n).channel_width == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("n, words", [(23, ["0.4783 wide", "+19.6 %", "n=20 and n=30"]),
                                      (25, ["0.44 wide", "+10.0 %", "n=20 and n=30"]),
                                      (55, ["n=50 and n=57"])])
def test_misrepresenting_n_is_refused_naming_the_nearest_good_n(n, words):
    with pytest.raises(fm.GeometryError) as err:
        fm.scene("paper", n=n)
    for w in words + ["allow_inexact_grid=true", "allowed: 1 %"]:
        assert w in str(err.value)


def test_good_n_of_the_paper_funnel():
    """Multiples of 10 below n = 57 (the first lucky one: 23 cells of 1/57, +0.9 %)."""
    assert [n for n in range(10, 60) if is_good_n(fm.Funnel(), n)] == [10, 20, 30, 40, 50, 57]
    assert nearest_good_n(fm.Funnel(), 23) == (20, 30)
    assert nearest_good_n(fm.Funnel(), 9) == (None, 10)


def test_override_runs_and_is_recorded():
    ds = fm.solve(fm.scene("funnel-newtonian", n=23, allow_inexact_grid=True))
    assert ds.attrs["allow_inexact_grid"] == 1
    assert ds.attrs["outlet_width_represented"] == pytest.approx(11 / 23, abs=1e-12)
    assert ds.attrs["outlet_width_error"] == pytest.approx(11 / 23 / 0.4 - 1, abs=1e-12)
    assert "0.4783 wide" in ds.attrs["grid_note"]
    assert float(ds["mask"].isel(y=0).sum()) == 11              # the mask agrees


def test_exact_grid_records_its_widths():
    ds = fm.solve(fm.scene("funnel-newtonian", n=20))
    assert ds.attrs["allow_inexact_grid"] == 0 and ds.attrs["grid_note"] == "none"
    assert ds.attrs["outlet_width_represented"] == pytest.approx(0.4, abs=1e-12)
    assert ds.attrs["channel_width_represented"] == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("geometry, n, width", [(FLAT30, 50, 0.44), (FLAT30, 100, 0.42),
                                                 (fm.Funnel(L0=0.05), 50, 0.12)])
def test_walls_flatter_than_45_degrees_warn_with_the_width(geometry, n, width):
    with pytest.warns(InexactGridWarning, match=f"{geometry.angle_deg:.1f} degrees are flatter"):
        sc = fm.scene("paper", n=n, L0=geometry.L0, H1=geometry.H1)
    rep = represent(sc.section, n)
    assert rep.outlet_width == pytest.approx(width, abs=1e-12) and not rep.problems()
    assert f"outlet {width:.4g} instead of" in rep.note()


def test_flat_walls_still_refuse_a_bad_n():
    """30 degrees at n = 21: 11 cells, 0.524 wide (+31 %), where the rule's best at
    h = 1/21 (corners on faces) is 2 L0 + 2 h = 0.495 (+24 %): this n is refused."""
    rep = represent(FLAT30, 21)
    assert abs(rep.outlet_error) > abs(rep.best_outlet_error) + 0.01
    with pytest.raises(fm.GeometryError, match="at best at this spacing"):
        check_grid(FLAT30, 21)


def test_steep_walls_do_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fm.scene("paper", n=50)
        fm.scene("paper", n=50, L0=0.4, H1=fm.Funnel.from_angle(80, L0=0.4).H1)


@pytest.mark.parametrize("changes, words", [
    (dict(L0=0.49, H1=0.99, n=100), "the funnel (H - H1 = 0.01) spans 1 rows"),
    (dict(H1=0.01, n=100), "the straight channel (H1 = 0.01) spans 1 rows"),
])
def test_funnel_or_channel_under_two_cells_high_is_refused(changes, words):
    with pytest.raises(fm.GeometryError) as err:
        fm.scene("paper", **changes)
    assert words in str(err.value) and "n=200" in str(err.value)
    fm.scene("paper", allow_inexact_grid=True, **changes)


def test_a_user_mask_is_not_checked_against_the_funnel():
    wedge = lambda x, y: np.abs(x) < 0.2 + 0.3 * y          # n = 23 would be refused without it
    grid = fm.Model(fm.scene("paper", n=23, mask=wedge)).grid
    assert grid.representation is None
    attrs = grid.representation_attrs()
    assert attrs["grid_note"].startswith("user mask")
    assert attrs["outlet_width_represented"] == pytest.approx(9 / 23, abs=1e-12)


@pytest.mark.parametrize("n, levels", [(40, []), (50, [20]), (100, [20, 50]),
                                       (200, [20, 50, 100]), (57, [30])])
def test_coarse_levels_are_good_grids_near_halves(n, levels):
    scene = fm.scene("paper", n=n)
    assert coarse_levels(scene.section, scene.n, scene.mask is not None) == levels
    assert all(is_good_n(scene.section, m) for m in levels)


def test_grid_sequencing_of_the_paper_scene_still_converges_fast():
    """Before the check: 5 fine iterations from n = 25 (9 there); now from n = 20 (9 there
    to the tolerance 1e-8; 7 to 1e-5, 5 to the coarse levels' own 1e-3, the same 5 fine
    ones each time; the coarse level takes 4 with every GMRES right-preconditioned)."""
    ds = fm.solve(fm.scene("paper", n=50))
    assert ds.attrs["converged"] == 1 and ds.attrs["iterations"] <= 5
    assert list(np.atleast_1d(ds.attrs["coarse_levels"])) == [20]
    assert list(np.atleast_1d(ds.attrs["coarse_iterations"])) == [4]


def test_refused_grid_through_the_cli(capsys):
    from fipymodel.cli import main
    assert main(["run", "paper", "--n", "23", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nearest good n: n=20 and n=30" in err.lower()
