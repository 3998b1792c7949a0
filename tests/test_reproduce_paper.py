"""studies/reproduce_paper.py --quick: every figure of the paper, from saved datasets.

One run (module fixture: n = 30, transient n = 20)
feeds all the tests below.
"""

import csv
import json
import math
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

from fipymodel import plotting

ROOT = pathlib.Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "studies" / "reproduce_paper.py"
FIGURES = range(3, 15)
LAMS = (0.05, 0.1, 0.125, 0.15, 0.2)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """Run the script in quick mode; (output dir, RESULT numbers, stdout)."""
    out = tmp_path_factory.mktemp("paper")
    env = dict(os.environ, MPLBACKEND="Agg")
    done = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--out-dir", str(out),
                           "--workers", "1"], capture_output=True, text=True, env=env,
                          cwd=ROOT, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    results = {}
    for line in done.stdout.splitlines():
        if line.startswith("RESULT "):
            results.update((k, float(v)) for k, v in (item.split("=") for item in line.split()[1:]))
    return out, results, done.stdout


@pytest.fixture(scope="module")
def datasets(run):
    out = run[0]
    loaded = {}
    for name in ("steady", "constant", "lam", "transient"):
        with xr.open_dataset(out / f"{name}.nc") as ds:
            loaded[name] = ds.load()
    return loaded


def read_curves(path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_every_figure_is_written(run):
    out, _, _ = run
    pngs = {int(p.name[3:5]): p for p in out.glob("fig*.png")}
    assert sorted(pngs) == list(FIGURES)
    for path in pngs.values():
        assert path.stat().st_size > 10_000, path.name       # a real plot, not an empty canvas


def test_figures_json_lists_twelve_figures(run):
    out, _, _ = run
    index = json.loads((out / "figures.json").read_text())
    assert sorted(int(k) for k in index) == list(FIGURES)
    for number, entry in index.items():
        assert (out / entry["file"]).is_file()
        assert entry["file"].startswith(f"fig{int(number):02d}_")
        assert "Paper:" in entry["caption"] and "\n" not in entry["caption"]
        if "data" in entry:
            assert (out / entry["data"]).is_file()
    # every section figure exposes its plotted curves
    assert all("data" in index[str(k)] for k in range(7, 15))


def test_datasets_are_the_requested_scenes(datasets):
    steady, constant, lam, transient = (datasets[k] for k in ("steady", "constant", "lam",
                                                               "transient"))
    assert int(steady.attrs["n"]) == 30 and int(transient.attrs["n"]) == 20
    assert steady.attrs["name"] == "paper" and transient.attrs["name"] == "paper-startup"
    assert constant.attrs["viscosity"] == "constant"
    assert float(constant["eta"].min()) == float(constant["eta"].max()) == \
        float(constant.attrs["eta0"])
    np.testing.assert_allclose(lam["lam"].values, LAMS)
    np.testing.assert_allclose(transient["time"].values, [0.00105, 0.0525, 0.105, 105.0, 120.0])
    assert list(transient["snapshot_reason"].values) == ["converged"] * 5
    assert bool(steady.attrs["converged"]) and bool(constant.attrs["converged"])
    assert np.all(lam["converged"].values == 1)


@pytest.mark.parametrize("name", ["steady", "constant", "lam", "transient"])
def test_datasets_are_finite_inside_the_mask(datasets, name):
    ds = datasets[name]
    inside = ds["mask"].values == 1
    assert inside.sum() > 0
    for field in ("vx", "vy", "p", "J", "eta"):
        values = ds[field].transpose(..., "y", "x").values
        assert np.all(np.isfinite(values[..., inside])), (name, field)


def test_result_numbers_are_finite(run):
    _, results, stdout = run
    expected = ["steady_max_abs_vy", "steady_max_p", "steady_outlet_mean_J",
                "constant_max_abs_vy", "transient_max_abs_vy_t4"]
    expected += [f"outlet_mean_J_lam{lam:g}" for lam in LAMS]
    for key in expected:
        assert key in results, stdout[-2000:]
    assert all(math.isfinite(v) for v in results.values())
    assert results["steady_max_abs_vy"] > 0 and results["steady_max_p"] > 0
    assert 1.0 <= results["steady_outlet_mean_J"] <= 20.0


def test_result_numbers_match_the_datasets(run, datasets):
    _, results, _ = run
    steady, lam = datasets["steady"], datasets["lam"]
    assert results["steady_max_abs_vy"] == pytest.approx(float(abs(steady["vy"]).max()),
                                                         rel=1e-5)
    for value in LAMS:
        outlet = float(lam["J"].sel(lam=value).isel(y=0).mean())
        assert results[f"outlet_mean_J_lam{value:g}"] == pytest.approx(outlet, rel=1e-5)


def test_fig14_plotted_curves_equal_the_lam_dataset(run, datasets):
    """The curves on Fig. 14 (left: J at y = 0.01 against x) are lam.nc's values."""
    out, _, _ = run
    lam = datasets["lam"]
    rows = read_curves(out / "fig14_J_for_several_lam.csv")
    for value in LAMS:
        for panel, where in (("left", {"y": 0.01}), ("right", {"x": 0.2})):
            curve = [r for r in rows if r["panel"] == panel and r["dataset"] == "lam"
                     and float(r["case_value"]) == pytest.approx(value)]
            expected = plotting.section_data(lam.sel(lam=value), "J", **where)
            along = "x" if "y" in where else "y"
            assert len(curve) == expected.size > 3, (panel, value)
            np.testing.assert_allclose([float(r["coordinate"]) for r in curve],
                                       expected[along].values, rtol=0, atol=1e-12)
            np.testing.assert_allclose([float(r["value"]) for r in curve], expected.values,
                                       rtol=1e-12)


def test_fig12_plotted_curves_equal_the_datasets(run, datasets):
    """Fig. 12: the dashed curves are constant.nc's, the solid ones steady.nc's."""
    out, _, _ = run
    rows = read_curves(out / "fig12_constant_vs_variable_velocity.csv")
    for name in ("steady", "constant"):
        curve = [r for r in rows if r["dataset"] == name and r["field"] == "|vy|"
                 and r["section"] == "y" and float(r["requested"]) == 0.01]
        expected = plotting.section_data(datasets[name], "|vy|", y=0.01)
        np.testing.assert_allclose([float(r["value"]) for r in curve], expected.values,
                                   rtol=1e-12)


def test_reuse_loads_the_saved_datasets(run):
    """--reuse with the same n computes nothing (and redraws every figure)."""
    out, _, _ = run
    env = dict(os.environ, MPLBACKEND="Agg")
    done = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--out-dir", str(out),
                           "--reuse"], capture_output=True, text=True, env=env, cwd=ROOT,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    lines = [line for line in done.stdout.splitlines() if line.startswith("dataset ")]
    assert len(lines) == 4 and all("(reused" in line for line in lines), done.stdout


def test_report_lists_every_statement_with_a_number(run):
    out = run[0]
    done = subprocess.run([sys.executable, str(ROOT / "studies" / "paper_report.py"),
                           "--out-dir", str(out)], capture_output=True, text=True, cwd=ROOT,
                          env=dict(os.environ, MPLBACKEND="Agg"), timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    report = (out / "REPORT.md").read_text()
    verdicts = json.loads((out / "report.json").read_text())
    assert [v["number"] for v in verdicts] == list(range(1, 9))
    for v in verdicts:
        assert f"| {v['number']} |" in report
        assert v["measured"] and all(math.isfinite(x) for x in v["measured"].values())
        assert set(v["tests"]) == set(v["checks"])           # every check says what it tests
        for name, tests in v["tests"].items():
            assert f"* **{name}**: " in report and tests in report
    # every table row has five cells (a "|" inside a cell is escaped)
    rows = [line for line in report.splitlines() if line.startswith("| ") and line[2].isdigit()]
    assert len(rows) == 8 and all(line.replace("\\|", "").count("|") == 6 for line in rows)
    # the Hagen-Poiseuille check: the paper's 1 % claim, measured on the channel
    assert verdicts[1]["measured"]["poiseuille_error_y0.5"] < 0.01
    for number in FIGURES:
        assert f"![Fig. {number}]" in report
    # statement 8 compares the two late snapshots, not t = 0.105 with t = 105
    assert verdicts[7]["measured"]["late_snapshot_t"] == 105.0
    assert verdicts[7]["measured"]["last_snapshot_t"] == 120.0


def test_time_maps_show_the_papers_four_times(run):
    index = json.loads((run[0] / "figures.json").read_text())
    for number in ("3", "4"):
        assert "t = 0.00105, 0.0525, 0.105, 105 " in index[number]["caption"]
