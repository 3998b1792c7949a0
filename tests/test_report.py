"""One typed report per solve, and nothing of it lost on the way to the Dataset."""

import numpy as np
import pytest

import fipymodel as fm


@pytest.fixture(scope="module")
def paper20():
    model = fm.Model(fm.scene("paper", n=20))
    state, report = fm.solve_steady(model)
    return model, state, report


def test_newton_report_is_typed_and_complete(paper20):
    model, state, report = paper20
    assert isinstance(report, fm.SolveReport) and report.converged
    # one residual record per iteration, the last one the reported residuals
    assert len(report.history) == report.iterations + 1
    assert report.history[-1] == report.residuals
    assert set(report.residuals) == {"momentum", "continuity", "microinertia"}
    t = report.timings
    assert t.assembly > 0 and t.linear > 0 and t.balances["microinertia"] > 0
    assert t.other >= -1e-9 * t.total            # the phases do not add up to more than the run
    assert [level.n for level in report.coarse_levels] == []      # n = 20 has no coarser level
    # the J rows join through block GMRES preconditioned by the flow factorisation
    assert report.linear.factorizations >= 1 and report.linear.krylov_iterations > 0


def test_every_report_field_reaches_the_dataset(paper20):
    model, state, report = paper20
    ds = fm.state_dataset(model, state, report)
    a = ds.attrs
    assert a["reason"] == report.reason and a["iterations"] == report.iterations
    assert a["wall_time_s"] == report.wall_time
    assert a["time_microinertia_s"] == report.timings.balances["microinertia"]
    assert a["linear_factorizations"] == report.linear.factorizations
    assert a["damped_steps"] == report.counters.damped_steps
    for name, value in report.residuals.items():
        assert a[f"residual_{name}"] == value
    assert a["balances"] == "flow, microinertia"


def test_simplec_reports_the_relaxation_it_used():
    """SIMPLEC corrects the pressure fully: its effective pressure relaxation is 1, not
    the scene's relax_pressure (which only SIMPLE uses)."""
    ds = fm.solve(fm.scene("channel", n=10, solver="simplec"))
    assert ds.attrs["effective_relax_velocity"] == 0.9
    assert ds.attrs["effective_relax_pressure"] == 1.0 and ds.attrs["relax_pressure"] == 0.2
    simple = fm.solve(fm.scene("channel", n=10, solver="simple", max_iterations=20000))
    assert simple.attrs["effective_relax_pressure"] == 0.2


def test_coarse_levels_are_in_the_report():
    model = fm.Model(fm.scene("funnel-newtonian", n=50))
    _, report = fm.solve_steady(model)
    assert [(lv.n, lv.reason) for lv in report.coarse_levels] == [(20, "converged")]
    assert report.timings.coarse_levels == pytest.approx(report.coarse_levels[0].wall_time)
    assert report.coarse_levels[0].iterations == 1            # Stokes, constant eta: linear


def test_transient_report_counts_steps_and_linear_work():
    ds = fm.solve(fm.scene("paper-startup", n=10, t_end=0.02, snapshots=(0.01, 0.02)))
    assert list(ds["steps_taken"].values) == sorted(ds["steps_taken"].values)
    assert ds.attrs["steps"] == int(ds["steps_taken"].values[-1])
    assert ds.attrs["linear_factorizations"] >= 1
    assert np.all(ds["snapshot_reason"].values == "converged")
