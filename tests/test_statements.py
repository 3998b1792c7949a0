"""The statement criteria themselves: they read the grid right, and each one
fails on a plausible wrong solution, naming the check that failed."""

import numpy as np
import pytest
import xarray as xr

import fipymodel as fm
from fipymodel.output import statements as st

N = 30


@pytest.fixture(scope="module")
def paper():
    model = fm.Model(fm.scene("paper", n=N))
    state, info = fm.solve_steady(model)
    return model, fm.state_dataset(model, state, info)


@pytest.fixture(scope="module")
def ds(paper):
    return paper[1]


@pytest.fixture(scope="module")
def constant():
    return fm.solve(fm.scene("paper", n=N, viscosity="constant"))


def changed(ds, **fields):
    """A copy of ``ds`` with some (y, x) fields replaced (NaN kept outside the medium)."""
    out = ds.copy(deep=True)
    inside = ds["mask"].values == 1
    for name, value in fields.items():
        out[name].values[:] = np.where(inside, value, np.nan)
    return out


def xy(ds):
    return np.meshgrid(ds["x"].values, ds["y"].values)


# -- where on the grid -------------------------------------------------------------

def test_wall_cells_are_the_cells_of_the_mesh_wall_faces(paper):
    model, ds = paper
    from_mesh = np.zeros(model.grid.mask.size, dtype=bool)
    cells = model.grid.cell_index[np.unique(model.disc.ops.id0[np.asarray(model.grid.walls)])]
    from_mesh[cells] = True
    np.testing.assert_array_equal(st.wall_cells(ds), from_mesh.reshape(model.grid.mask.shape))


def test_outlet_values_are_the_cells_on_outlet_faces(paper):
    model, ds = paper
    outlet = model.disc.ops.id0[np.asarray(model.grid.outlet)]
    J = model.grid.to_full(ds["J"].values[model.grid.mask])   # round trip through the mask
    assert sorted(st.outlet_values(ds, "J")) == pytest.approx(
        sorted(ds["J"].values[model.grid.mask][outlet]))
    assert np.isfinite(J).sum() == model.grid.number_of_cells


def test_every_check_says_what_it_tests(ds, constant):
    for verdict in (st.statement_1(ds), st.statement_3(ds), st.statement_4(ds),
                    st.statement_5(ds), st.statement_6(ds, constant)):
        assert set(verdict.tests) == set(verdict.checks), verdict.number
        assert all(len(text) > 20 for text in verdict.tests.values())


# -- 1: symmetry, threshold from the solver tolerance ------------------------------

def test_symmetry_threshold_is_100_tolerances(ds):
    assert st.symmetry_threshold(ds) == pytest.approx(100 * ds.attrs["tolerance"])
    loose = ds.copy()
    loose.attrs = {**ds.attrs, "tolerance": 1e-6}
    assert st.symmetry_threshold(loose) == pytest.approx(1e-4)


def antisymmetric_bump(ds, name, size):
    """Add ``size`` x max|f| times an odd pattern in x to ``name`` (a mirror defect)."""
    X, Y = xy(ds)
    f = ds[name].values
    return changed(ds, **{name: f + size * np.nanmax(np.abs(f)) * np.sin(np.pi * X) * Y / 2})


def test_converged_solve_with_calibration_level_asymmetry_passes(ds):
    """Two calibration cases converged to 1e-8 were asymmetric by 1.1e-7 to 1.3e-7
    and failed the old 1e-8 threshold; that level must pass."""
    verdict = st.statement_1(antisymmetric_bump(ds, "p", 1.3e-7))
    assert 1e-7 < verdict.measured["asymmetry_p"] < 2e-7
    assert verdict.holds


def test_symmetry_criterion_detects_a_perturbation_above_the_threshold(ds):
    assert st.statement_1(ds).holds
    limit = st.symmetry_threshold(ds)
    for size, fails in ((0.4 * limit, False), (2 * limit, True)):
        bad = ds.copy(deep=True)
        bad["p"].values[10, 3] += size * float(np.nanmax(np.abs(ds["p"].values)))
        verdict = st.statement_1(bad)
        assert verdict.failed_checks() == (["p symmetric"] if fails else []), size


def test_a_mirrored_instead_of_antisymmetric_vx_fails(ds):
    verdict = st.statement_1(changed(ds, vx=np.abs(ds["vx"].values)))
    assert verdict.failed_checks() == ["vx symmetric"]


# -- 3: pressure, away from the outlet corner --------------------------------------

def test_pressure_maximum_is_judged_away_from_the_outlet_corner(ds):
    """At n = 30 the overall max p sits in the corner rows (y = 0.05); the
    judged one is above y = 0.05, at the wall, and both are reported."""
    verdict = st.statement_3(ds)
    m = verdict.measured
    assert verdict.holds, verdict.failed_checks()
    assert m["y_of_max_p_with_corner"] <= st.CORNER_ZONE + 1e-9 < m["y_of_max_p"]
    assert m["max_p_with_corner"] > m["max_p"] and m["corner_max_over_max_p"] > 1
    assert m["fraction_funnel_rows_max_at_wall"] == 1.0


def axis_peaked_pressure(ds):
    """p with its maximum on the axis in the funnel (decreasing toward the walls)."""
    X, Y = xy(ds)
    width = np.nanmax(np.where(ds["mask"].values == 1, np.abs(X), np.nan), axis=1)[:, None]
    p = ds["p"].values
    axis = st.centreline(ds, "p")[:, None]
    return np.where(Y < 0.3, axis * (1.6 - np.abs(X) / width), p)


def test_pressure_highest_on_the_axis_fails(ds):
    verdict = st.statement_3(changed(ds, p=axis_peaked_pressure(ds)))
    failed = verdict.failed_checks()
    assert {"max near a slanted wall", "highest at the wall in every funnel row"} <= set(failed)
    assert "constant across y = 0.9" not in failed


def test_a_corner_spike_does_not_make_the_wall_the_maximum(ds):
    """The old criterion took the overall maximum: a spike in the outlet corner
    cell next to the wall made an axis-peaked p pass."""
    p = axis_peaked_pressure(ds)
    row = ds["mask"].values[1] == 1
    p[1, np.flatnonzero(row)[-1]] = 3 * np.nanmax(p)
    verdict = st.statement_3(changed(ds, p=p))
    assert verdict.measured["y_of_max_p_with_corner"] < st.CORNER_ZONE + 1e-9
    assert "max near a slanted wall" in verdict.failed_checks()


# -- 4: J near J* at the walls, in every row ---------------------------------------

def test_wall_J_is_judged_in_every_row_and_fails_high_up(ds):
    """The inlet brings J0 down the walls: wall J is near J* only part way up."""
    verdict = st.statement_4(ds)
    m = verdict.measured
    assert "J* at the walls at all heights" in verdict.failed_checks()
    assert m["max_wall_J"] > 0.9 * ds.attrs["J0"] and m["y_of_max_wall_J"] > 0.95
    assert 0.5 < m["wall_J_near_Jstar_to_y"] < 0.8 and m["fraction_rows_wall_J_near_Jstar"] < 1


def test_J_star_on_every_wall_cell_passes_the_row_check(ds):
    J = np.where(st.wall_cells(ds), 1.0, ds["J"].values)
    verdict = st.statement_4(changed(ds, J=J))
    assert verdict.checks["J* at the walls at all heights"]
    assert verdict.measured["fraction_rows_wall_J_near_Jstar"] == 1.0


def test_J0_at_the_walls_fails(ds):
    J = np.where(st.wall_cells(ds), ds.attrs["J0"], ds["J"].values)
    failed = st.statement_4(changed(ds, J=J)).failed_checks()
    assert {"J* at the walls at all heights", "J* at the funnel walls"} <= set(failed)


# -- 5: dead zones against a straight wall -----------------------------------------

def test_dead_zone_found_at_the_slanted_walls(ds):
    verdict = st.statement_5(ds)
    m = verdict.measured
    assert verdict.holds, verdict.failed_checks()
    assert m["dead_zone_fraction_of_band"] > 2 * st.DEAD_FRACTION      # 0.079 at n = 30
    assert 0.2 < m["y_of_min_ratio"] < 0.35                            # top of the slanted walls


def test_a_straight_channel_has_no_dead_zone():
    """The old criterion (median wall-cell |vy| under 10 % of max) passed here:
    no-slip makes every wall cell slow."""
    verdict = st.statement_5(fm.solve(fm.scene("channel", n=N)))
    assert "dead zones at the slanted walls" in verdict.failed_checks()
    assert verdict.measured["slanted_wall_band_cells"] == 0


def test_a_channel_like_profile_in_the_funnel_has_no_dead_zone(ds):
    """vy a parabola across every row with the row's flow rate: slow only at the
    wall itself, as in a straight channel."""
    X, _ = xy(ds)
    inside = ds["mask"].values == 1
    vy = ds["vy"].values
    h = float(ds.attrs["h"])
    width = np.nanmax(np.where(inside, np.abs(X), np.nan), axis=1)[:, None] + h / 2
    flow = np.nansum(vy, axis=1)[:, None] * h
    parabola = 0.75 * flow / width * (1 - (X / width) ** 2)
    verdict = st.statement_5(changed(ds, vy=parabola))
    assert verdict.failed_checks() == ["dead zones at the slanted walls"]
    assert verdict.measured["dead_zone_fraction_of_band"] < st.DEAD_FRACTION


# -- 6: cell by cell ----------------------------------------------------------------

def test_variable_viscosity_is_slower_and_grinds_more_in_every_cell(ds, constant):
    verdict = st.statement_6(ds, constant)
    assert verdict.holds, verdict.measured
    assert verdict.measured["fraction_cells_lower_speed"] == 1.0


def test_swapped_solutions_fail_both_checks(ds, constant):
    verdict = st.statement_6(constant, ds)
    assert verdict.failed_checks() == ["lower speed everywhere", "lower J everywhere"]
    assert verdict.measured["fraction_cells_lower_J"] == 0.0


def test_the_same_solution_twice_fails(ds):
    assert st.statement_6(ds, ds).failed_checks() == ["lower speed everywhere",
                                                      "lower J everywhere"]


def test_one_cell_with_higher_J_fails(ds, constant):
    """The old summaries (outflow, axis |vy|, outlet J, mean J) pass here."""
    J = ds["J"].values.copy()
    J[20, 15] = constant["J"].values[20, 15] * 1.01
    verdict = st.statement_6(changed(ds, J=J), constant)
    assert verdict.failed_checks() == ["lower J everywhere"]
    assert verdict.measured["fraction_cells_lower_J"] == pytest.approx(
        1 - 1 / int((ds["mask"].values == 1).sum()))


# -- 7 --------------------------------------------------------------------------------

def test_lam_criterion_reads_the_order_of_the_outlet_means(ds):
    base = ds.expand_dims(lam=[0.05, 0.2]).copy(deep=True)
    J = base["J"].values
    J[1] = np.where(np.isfinite(J[1]), 1.1, np.nan)      # lam = 0.2: J = 1.1 everywhere
    verdict = st.statement_7(base)
    assert verdict.holds and verdict.measured["outlet_fraction_J_below_1.25_lam0.2"] == 1.0
    J[1] = np.where(np.isfinite(J[1]), 30.0, np.nan)
    assert not st.statement_7(base).holds


# -- 8: late snapshots (synthetic transients built from the steady state) ----------

def transient(snapshots, reasons=None):
    """A transient Dataset from ``[(t, Dataset), ...]`` (and per-snapshot reasons)."""
    ds = xr.concat([d.drop_vars("mask").expand_dims(time=[t]) for t, d in snapshots], dim="time",
                   combine_attrs="override")
    ds["mask"] = snapshots[-1][1]["mask"]
    ds["snapshot_reason"] = ("time", np.asarray(reasons or ["converged"] * len(snapshots)))
    return ds


def early(ds):
    """A plausible first snapshot: vx only in the funnel."""
    _, Y = xy(ds)
    return changed(ds, vx=np.where(Y < 0.3, ds["vx"].values, 0.0) * 1e-3)


def test_late_snapshots_equal_to_the_steady_state_pass(ds):
    verdict = st.statement_8(transient([(0.001, early(ds)), (105.0, ds), (120.0, ds)]), ds)
    assert verdict.holds, (verdict.failed_checks(), verdict.measured)


def test_late_snapshots_that_still_change_fail(ds):
    moving = changed(ds, vy=ds["vy"].values * 0.99, J=ds["J"].values * 1.01)
    verdict = st.statement_8(transient([(0.001, early(ds)), (105.0, moving), (120.0, ds)]), ds)
    assert verdict.failed_checks() == ["late flow unchanged", "late J unchanged"]


def test_an_early_and_a_late_snapshot_are_not_two_late_snapshots(ds):
    """The old attribute compared t = 0.105 with t = 105 because they were the last two."""
    verdict = st.statement_8(transient([(0.001, early(ds)), (0.105, early(ds)), (105.0, ds)]), ds)
    assert "two late snapshots" in verdict.failed_checks()


def test_an_unconverged_snapshot_fails(ds):
    verdict = st.statement_8(transient([(0.001, early(ds)), (105.0, ds), (120.0, ds)],
                                       ["converged", "converged", "max-iterations"]), ds)
    assert verdict.failed_checks() == ["every step converged"]


def test_the_centreline_is_x_equal_zero_on_an_even_grid():
    """n = 10 puts a face, not a centre, on x = 0: the centre line is the mean of the two
    central columns.  Held by symmetry on Eringen's channel: omega is odd in x, so it is 0
    on x = 0 (measured 3.6e-17), while either central column alone holds omega(+-h/2),
    0.23 of the maximum; vy is even, so the centre line equals either central column."""
    ds = fm.solve(fm.scene("channel-micropolar", n=10))
    assert ds.sizes["x"] % 2 == 0
    omega = st.centreline(ds, "omega")
    assert np.abs(omega).max() < 1e-12 * np.nanmax(np.abs(ds["omega"].values))
    column = ds["vy"].values[:, ds.sizes["x"] // 2]
    np.testing.assert_allclose(st.centreline(ds, "vy"), column, rtol=1e-12)
