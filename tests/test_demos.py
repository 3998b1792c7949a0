"""The teaching demos in studies/demos run in --quick mode and print what they claim.

Each demo prints ``RESULT name=value ...``; the bounds below are set from the
values measured at the quick grids (stated per test) with a margin.
"""

import os
import pathlib
import subprocess
import sys

import pytest

DEMOS = pathlib.Path(__file__).resolve().parents[1] / "studies" / "demos"


def run_demo(name, out_dir) -> dict:
    """Run ``name`` --quick; its RESULT numbers by key (asserts exit 0 and the PNG)."""
    env = dict(os.environ, MPLBACKEND="Agg")
    done = subprocess.run([sys.executable, str(DEMOS / f"{name}.py"), "--quick",
                           "--out-dir", str(out_dir)], capture_output=True, text=True,
                          env=env, cwd=DEMOS.parents[1], timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    assert (out_dir / f"{name}.png").is_file()
    results = {}
    for line in done.stdout.splitlines():
        if line.startswith("RESULT "):
            results.update((k, float(v)) for k, v in (item.split("=") for item in line.split()[1:]))
    assert results, done.stdout
    return results


def test_demos_are_percent_scripts():
    for path in sorted(DEMOS.glob("*.py")):
        text = path.read_text()
        assert text.startswith("# %% [markdown]"), path.name
        assert "\n# %%\n" in text and "--quick" in text and "--out-dir" in text, path.name


def test_channel_simple(tmp_path):
    r = run_demo("channel_simple", tmp_path)
    # measured at n = 16: 0.53 % (0.084 % at n = 40), p = p0 y to 6e-8, 154 sweeps
    assert r["poiseuille_rel_error"] < 0.02
    assert r["pressure_max_error"] < 1e-6
    assert r["simple_sweeps"] > 50                  # plain SIMPLE: many sweeps, not Newton's few


def test_funnel_pressure(tmp_path):
    r = run_demo("funnel_pressure", tmp_path)
    L0s = (0.1, 0.2, 0.3, 0.4, 0.5)
    mean = [r[f"mean_p_L0_{L0:g}"] for L0 in L0s]
    top = [r[f"max_p_L0_{L0:g}"] for L0 in L0s]
    # measured at n = 20: mean p 0.328, 0.282, 0.173, 0.077, 1e-15;
    # max p 0.877, 0.874, 0.794, 0.488, 3e-15.  Max p is decreasing here, but
    # only by 0.3 % from L0 = 0.1 to 0.2, and at n = 40 it is not (0.974 < 0.982,
    # a corner value): assert the strict decrease on the mean, and on max p
    # from L0 = 0.2 on.
    assert all(a > b for a, b in zip(mean, mean[1:]))
    assert all(a > b for a, b in zip(top[1:], top[2:]))
    assert top[0] > 0.9 * top[1]
    assert abs(top[-1]) < 1e-10 and abs(mean[-1]) < 1e-10            # the channel: p = 0


def test_grinding_streamline(tmp_path):
    r = run_demo("grinding_streamline", tmp_path)
    # measured at n = 20: upwind 10.3 %, TVD 1.31 %; orders 0.82 and 1.83 over n = 10, 20
    assert r["tvd_error"] < r["upwind_error"]
    assert r["tvd_error"] < 0.3 * r["upwind_error"]
    assert r["tvd_error"] < 0.02 and r["upwind_error"] < 0.15
    assert r["tvd_order"] > 1.5 and r["upwind_order"] > 0.6


def test_stiff_sink(tmp_path):
    r = run_demo("stiff_sink", tmp_path)
    # measured: limit 2/(alpha p) = 6.667e-4, first blow-up in the scan at 6.70e-4
    # (1.005 x); the transient at n = 10 with dt = 15 x the limit keeps J in
    # [0.575, 1.02] (J starts at 0 in the empty crusher)
    limit = r["explicit_limit_dt"]
    assert limit == pytest.approx(2 / (1e4 * 0.3), rel=1e-5)
    assert limit < r["observed_blowup_dt"] <= 1.01 * limit
    assert r["explicit_blows_up_at_0.5_limit"] == 0 and r["explicit_blows_up_at_0.9_limit"] == 0
    assert r["explicit_blows_up_at_1.1_limit"] == 1 and r["explicit_blows_up_at_2_limit"] == 1
    assert r["implicit_ode_bounded"] == 1
    assert r["transient_dt_over_limit"] > 10
    assert r["transient_bounded"] == 1
    assert 0 <= r["transient_min_J"] and r["transient_max_J"] <= 20


def test_lid_driven_cavity(tmp_path):
    r = run_demo("lid_driven_cavity", tmp_path)
    # measured at n = 32: max |u - u_Ghia| = 0.0232 (0.0111 at n = 64), min u = -0.1877
    assert r["cavity_max_deviation"] < 0.035
    assert -0.23 < r["cavity_min_u"] < -0.17


def test_viscosity_laws(tmp_path):
    """Power law against the paper's exponential law (measured at n = 20: outflow 0.350
    against 0.261, outlet J 8.62 against 6.79): the thinner law flows more and grinds less."""
    r = run_demo("viscosity_laws", tmp_path)
    assert r["outflow_power"] > 1.2 * r["outflow_exponential"]
    assert r["outlet_J_power"] > r["outlet_J_exponential"] + 1.0
