"""The paper's qualitative statements (docs/model.md section 7) on the default scene.

The criteria live in ``fipymodel.output.statements`` (the module constants state
their thresholds and why; each check says what it tests); here they are
applied to the ``paper`` scene at n = 50.  Statements 1, 2, 3, 5 and 6 hold;
statement 4 fails high up the walls (pinned, with where), statement 7
depends on the reading of lam in eq. 2.8 (see the README and
studies/output/calibration).  Statement 8 is in test_transient.py.
"""

import pytest

import fipymodel as fm
from fipymodel.output import statements as st

N = 50


@pytest.fixture(scope="module")
def paper():
    ds = fm.solve(fm.scene("paper", n=N))
    assert ds.attrs["reason"] == "converged"
    return ds


@pytest.fixture(scope="module")
def constant_eta0():
    return fm.solve(fm.scene("paper", n=N, viscosity="constant"))


def check(verdict):
    assert verdict.holds, f"statement {verdict.number} fails: {verdict.failed_checks()}; " \
                          f"measured {verdict.measured}"
    return verdict


def test_1_symmetry(paper):
    check(st.statement_1(paper))


def test_2_hagen_poiseuille_in_the_straight_channel():
    v = check(st.statement_2(fm.solve(fm.scene("channel", n=N))))
    assert v.measured["poiseuille_error_y0.5"] < 0.01


def test_3_pressure(paper):
    check(st.statement_3(paper))


def test_4_microinertia_fails_high_up_the_walls(paper):
    """J* at the walls "at all heights" does not hold: the inlet brings J0 and
    the wall layer is ground on the way down, so the wall J is near J* only
    from the outlet to y = 0.77 (n = 50; to 0.855 at n = 100).  The other three
    checks hold."""
    v = st.statement_4(paper)
    assert v.failed_checks() == ["J* at the walls at all heights"], v.measured
    assert v.measured["wall_J_near_Jstar_from_y"] <= 0.05
    assert 0.7 < v.measured["wall_J_near_Jstar_to_y"] < 0.85
    assert v.measured["max_wall_J"] > 0.95 * paper.attrs["J0"]


def test_5_velocities(paper):
    check(st.statement_5(paper))


def test_6_variable_viscosity_is_slower_and_grinds_more(paper, constant_eta0):
    """Cell by cell at n = 50 (at n = 100 J is higher in the two inlet corner cells)."""
    v = check(st.statement_6(paper, constant_eta0))
    assert v.measured["fraction_cells_lower_J"] == 1.0


@pytest.mark.slow
def test_6_fails_in_the_inlet_corners_at_n_100():
    """At n = 100 (16 s) J with variable viscosity is 0.1 % higher than with
    eta0 in the top-row wall cells: the statement fails there, by cell."""
    v = st.statement_6(fm.solve(fm.scene("paper", n=100)),
                       fm.solve(fm.scene("paper", n=100, viscosity="constant")))
    assert v.failed_checks() == ["lower J everywhere"]
    assert v.measured["y_of_max_J_ratio"] > 0.99 and v.measured["max_J_ratio"] < 1.01


def outlet_means(name, lams=(0.05, 0.125, 0.2)):
    sweep = fm.sweep(fm.scene(name, n=N), lam=list(lams), workers=1, progress=False)
    return st.statement_7(sweep)


def test_7_fails_under_eq_2_8_as_printed():
    """Under exp(-lam (J - 1)) a larger lam lowers eta for every J > 1: the medium
    flows faster, spends less time under pressure and keeps a HIGHER outlet J
    (all 19 calibration pairs, studies/output/calibration).  Pinned here."""
    v = outlet_means("paper")
    means = [v.measured[f"outlet_mean_J_lam{lam:g}"] for lam in (0.05, 0.125, 0.2)]
    assert means[0] < means[1] < means[2] and not v.holds


def test_7_direction_holds_with_lam_as_a_width():
    """The paper-width scene (exp(-(J - 1)/lam), eta0 = 0.1, eta_star = 0.3): a
    larger lam lowers the outlet J, but J stays above J* over most of the outlet
    at lam = 0.2 (the calibration found no pair with both and statement 4)."""
    v = outlet_means("paper-width")
    assert v.checks["larger lam, lower outlet J"]
    assert v.measured["outlet_fraction_J_below_1.25_lam0.2"] < 0.8
