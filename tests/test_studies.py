"""Every study script runs in its quick mode (subprocess, Agg backend)."""

import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

STUDIES = pathlib.Path(__file__).parents[1] / "studies"
ENV = {**os.environ, "MPLBACKEND": "Agg"}


def assert_cf_clean(path):
    """The CF-1.8 checker of tests/test_cf_checker.py finds nothing in ``path``."""
    from test_cf_checker import cf_messages
    assert cf_messages(path) == {"errors": [], "warnings": [], "suggestions": []}, path


def run(script, *args, timeout=600):
    r = subprocess.run([sys.executable, str(STUDIES / script), *args], capture_output=True,
                       text=True, env=ENV, timeout=timeout)
    assert r.returncode == 0, r.stderr[-2000:]
    return r.stdout


@pytest.mark.slow      # 33 s with the micropolar and thermal rows: keeps the default run < 10 min
def test_work_precision_quick(tmp_path, monkeypatch):
    """The micropolar rows are run on their own and merged into the others' netCDF
    (--problems, --merge): the file then holds every quick case."""
    run("work_precision.py", "--quick", "--out-dir", str(tmp_path), "--repeat", "1",
        "--problems", "poiseuille", "characteristic", "manufactured", "paper")
    run("work_precision.py", "--quick", "--out-dir", str(tmp_path), "--repeat", "1",
        "--problems", "micropolar-channel", "--merge")
    run("work_precision.py", "--quick", "--out-dir", str(tmp_path), "--repeat", "2",
        "--problems", "thermal-channel", "--merge")
    assert (tmp_path / "work_precision.png").stat().st_size > 0
    assert_cf_clean(tmp_path / "work_precision.nc")
    monkeypatch.syspath_prepend(str(STUDIES))
    from work_precision_plot import load
    ds = load(tmp_path / "work_precision.nc")
    # 12 cases on n = 25, 50 and the paper's two (coupled) on its quick grids n = 10, 20, 40
    # (Richardson needs three): the others are read on their own grids
    assert len(ds["case"]) == 14 and "paper-outflow/coupled" in ds["case"].values
    assert list(ds["n"].values) == [10, 20, 25, 40, 50]
    ds = ds.sel(n=[25, 50])
    assert "poiseuille/simplec" in ds["case"].values
    assert ds["repeats"].sel(case="thermal-channel/coupled") == 2      # --repeat per merged run
    assert ds["repeats"].sel(case="poiseuille/coupled") == 1
    # channel-thermal (beta = 0) against Pe Ec S^2 (L^4 - x^4) / (12 eta), second order:
    # 4x per halving (measured n = 25 -> 50: 6.70e-3 -> 1.68e-3, ratio 3.99); the issue's
    # 0.5 % (at n = 40) holds at n = 50
    T = ds["error"].sel(case="thermal-channel/coupled").values
    assert T[0] / T[1] >= 3.4 and T[1] < 5e-3
    # channel-micropolar (N L = 3) against Eringen's solution, second order: 4x per
    # halving (measured n = 25 -> 50: vy 6.28e-4 -> 1.55e-4, omega 9.69e-3 -> 2.48e-3);
    # the accuracy (vy < 0.5 %, omega < 1 % at n = 40) holds at n = 50
    vy = ds["error"].sel(case="micropolar-channel-vy/coupled").values
    omega = ds["error"].sel(case="micropolar-channel-omega/coupled").values
    assert vy[0] / vy[1] >= 3.4 and omega[0] / omega[1] >= 3.4
    assert vy[1] < 5e-3 and omega[1] < 1e-2
    # SIMPLEC stops at residual 1e-8 with the discrete answer 5.5e-6 (relative) away from
    # the coupled one: the vy errors differ by 0.7 %, omega's by 0.03 % (margin ~3x)
    vy_s = ds["error"].sel(case="micropolar-channel-vy/simplec").values[0]
    omega_s = ds["error"].sel(case="micropolar-channel-omega/simplec").values[0]
    assert abs(vy_s - vy[0]) < 0.02 * vy[0] and abs(omega_s - omega[0]) < 1e-3 * omega[0]
    # the wall time of each solve: SIMPLEC's 383 sweeps against one Newton step (measured 13x)
    wall = ds["wall_time"].sel(n=25)
    assert wall.sel(case="micropolar-channel-vy/simplec") > wall.sel(
        case="micropolar-channel-vy/coupled")
    err = ds["error"].sel(case="poiseuille/coupled").values
    assert np.all(np.isfinite(err)) and err[1] < err[0] / 3      # second order: 4x per halving
    up = ds["error"].sel(case="characteristic/upwind").values
    tvd = ds["error"].sel(case="characteristic/tvd").values
    assert np.all(tvd < up)
    # both solver paths reach the same discrete answer (measured: 3e-7 relative at n = 25)
    coupled = ds["error"].sel(case="manufactured-velocity/stokes").values[0]
    simplec = ds["error"].sel(case="manufactured-velocity/stokes-simplec").values[0]
    assert abs(simplec - coupled) < 1e-4 * coupled


@pytest.mark.slow      # 35 s: the Richardson reference (18 s) and three marches at n = 25
def test_work_precision_startup_quick(tmp_path, monkeypatch):
    """The start-up transient's rows (paper-startup n = 25, early snapshots t <= 0.105,
    against a fixed-step Richardson reference; measured: default 9 steps, error 0.530;
    time_tolerance 1e-1 23 steps, 0.195; 1e-2 60 steps, 0.168).  The largest error is
    the one at t = 0.00105; at t = 0.105 it falls 0.0816 -> 0.0324 per decade of
    tolerance (2.5x; BDF1 with a local-error control: error ~ tol^(1/2), 3.2x)."""
    text = run("work_precision.py", "--quick", "--out-dir", str(tmp_path), "--repeat", "1",
               "--problems", "startup")
    assert_cf_clean(tmp_path / "work_precision.nc")
    assert (tmp_path / "work_precision.png").stat().st_size > 0
    monkeypatch.syspath_prepend(str(STUDIES))
    from work_precision_plot import load
    ds = load(tmp_path / "work_precision.nc")
    assert list(ds["case"].values) == ["startup/default", "startup/tol-1e-1", "startup/tol-1e-2"]
    assert list(ds["n"].values) == [25]
    err = ds["error"].sel(n=25).values
    wall = ds["wall_time"].sel(n=25).values
    # a tighter tolerance, a smaller error; the default beats the initial state (zero
    # velocity: error 1) and is 2.7x the 1e-1 march's
    assert err[0] > err[1] > err[2] > 0 and err[0] < 1 and err[0] > 2 * err[1]
    assert np.all(np.isfinite(wall)) and np.all(wall > 0)
    assert wall[2] > wall[0]                   # 60 steps against 9 (measured 3.7 s, 1.0 s)
    # per snapshot (printed): the reference's Richardson correction (an estimate of the
    # error of its dt/2 march) is below half of every march's error at that snapshot
    marches = [[float(e) for e in line.split(": ")[-1].split(", ")]
               for line in text.splitlines() if line.startswith("startup n=25 time_tolerance=")]
    corrections = [float(line.split()[-1]) for line in text.splitlines()
                   if line.startswith("startup n=25 reference ")]
    assert len(marches) == 3 and len(corrections) == 3
    assert all(c < 0.5 * min(m[k] for m in marches) for k, c in enumerate(corrections))
    assert max(marches[1]) == pytest.approx(err[1], rel=1e-3)
    assert marches[1][2] > 2 * marches[2][2]        # t = 0.105, 1e-1 -> 1e-2 (measured 2.5x)


def test_work_precision_figure_has_a_panel_per_problem_and_a_colour_per_path(monkeypatch):
    """A synthetic study (no solve): problems a, b, d drawn, c (no finite error) not; each
    solver path keeps its colour and marker on every panel, one legend entry each, and
    the order written at the line's end is the fitted one (error ~ n^-2 here: "2.0")."""
    monkeypatch.syspath_prepend(str(STUDIES))
    import matplotlib.pyplot as plt
    from work_precision_plot import figure
    n = np.array([25, 50, 100])
    cases = ["a/coupled", "a/simplec", "b/coupled", "b/my-new-path", "c/coupled", "d/tvd"]
    error = np.array([n ** -2.0, 2 * n ** -2.0, 3 * n ** -1.0, n ** -1.0, np.full(3, np.nan),
                      n ** -1.5])
    ds = xr.Dataset({"error": (("case", "n"), error),
                     "wall_time": (("case", "n"), np.tile(n / 100.0, (6, 1)))},
                    coords={"case": cases, "n": n})
    fig = figure(ds)
    assert [ax.get_title() for ax in fig.axes] == ["a", "b", "d"]
    styles = {}
    for ax in fig.axes:
        for line in ax.get_lines():
            styles.setdefault(line.get_label(), set()).add((line.get_color(), line.get_marker()))
    assert set(styles) == {"coupled Newton", "SIMPLEC", "coupled, TVD J", "my-new-path"}
    assert all(len(s) == 1 for s in styles.values())                # the same on every panel
    assert len({s.pop() for s in styles.values()}) == 4              # and distinct paths differ
    assert [t.get_text() for t in fig.legends[0].get_texts()] == [
        "coupled Newton", "SIMPLEC", "coupled, TVD J", "my-new-path"]
    assert [t.get_text() for t in fig.axes[0].texts] == ["2.0", "2.0"]
    assert "not drawn: c" in fig.get_suptitle()
    plt.close(fig)
    ds["repeats"] = ("case", [3, 3, 1, 1, 1, 1])          # merged from runs with another --repeat
    fig = figure(ds)
    assert ("least of 3 solves per point after a warm-up for a, one solve per point for the "
            "others") in fig.get_suptitle()
    plt.close(fig)


def test_work_precision_times_are_the_least_of_the_repeats_after_a_warm_up(monkeypatch):
    """best_of keeps the last result and the least time; series solves the first grid
    once untimed before the timed points (a cold start of 9 s is never reported)."""
    monkeypatch.syspath_prepend(str(STUDIES))
    import work_precision
    walls = iter([3.0, 1.0, 2.0])
    assert work_precision.best_of(lambda: ("result", next(walls)), 3) == ("result", 1.0)
    calls = []

    def point(n):
        calls.append(n)
        return f"error at {n}", 9.0 if len(calls) == 1 else n + len(calls) % 2
    assert work_precision.series(point, [25, 50], repeat=2) == [
        (25, "error at 25", 25.0), (50, "error at 50", 50.0)]
    assert calls == [25, 25, 25, 50, 50]
    with pytest.raises(ValueError, match="repeat=0"):
        work_precision.best_of(lambda: (None, 1.0), 0)


@pytest.mark.slow      # 122 s (micropolar rows 13 s, thermal 25 s): keeps the default run < 10 min
def test_stability_quick(tmp_path):
    out = tmp_path / "stability.md"
    text = run("stability_extremes.py", "--quick", "--out", str(out))
    table = out.read_text()
    assert "FAILED-CHECK" not in table
    assert table.count("| yes |") >= 15 and table.count("| rejected |") == 4
    assert "paper (reference)" in text
    # the micropolar cases on paper-micropolar (kappa/eta0 = 1e3, N L = 200, transients
    # with s = 0 and s = 1) all converge and pass the checks (measured at n = 20 and 50)
    micropolar = [ln for ln in table.splitlines() if ln.startswith("| micropolar ")]
    assert len(micropolar) == 5 and all("| yes | converged |" in ln for ln in micropolar)
    # thermal: Pe = 1e4, beta = 10 and 0.95 Lambda_c converge on the lower branch; 1.1
    # Lambda_c stops above the fold, as that case expects
    thermal = {ln.split(" | ")[0][2:]: ln for ln in table.splitlines() if ln.startswith("| thermal ")}
    above = thermal.pop("thermal channel 1.1 Lambda_c (above the fold)")
    assert "| stopped (expected) | no-steady-state |" in above
    assert len(thermal) == 3 and all("| yes | converged |" in ln and "branch: lower" in ln
                                     for ln in thermal.values())


def test_stability_case_that_expects_a_stop_fails_its_check_when_it_converges(monkeypatch):
    """A case that names the stop it expects (the thermal fold) is FAILED-CHECK if it converges."""
    monkeypatch.syspath_prepend(str(STUDIES))
    import stability_extremes
    row = stability_extremes.run_case("below the fold", {"scene": "channel-thermal",
                                                         "expect": "no-steady-state"}, 10)
    assert row["converged"] == "FAILED-CHECK" and "expected to stop with no-steady-state" in row["message"]


def test_stability_merge_keeps_other_rows(tmp_path):
    """--cases reruns some rows and --merge puts them into the tracked n = 50 table,
    the other rows unchanged (a bad-input case: rejected before any solve)."""
    tracked = (STUDIES / "output" / "stability.md").read_text()
    out = tmp_path / "stability.md"
    out.write_text(tracked.replace("parameter eta0=nan must be finite", "stale message"))
    run("stability_extremes.py", "--cases", "bad input: eta0=nan", "--merge", "--out", str(out))
    rows, old = out.read_text().splitlines(), tracked.splitlines()
    assert len(rows) == len(old) and "stale message" not in out.read_text()
    assert [r for r in rows if r.startswith("| ")] == [r for r in old if r.startswith("| ")]


def test_benchmark_smoke():
    """The benchmark's table, parsed: both solvers converge on the grid the scene builds;
    the Stokes funnel is linear, so Newton needs exactly one iteration, and SIMPLEC takes
    120 sweeps (deterministic: re-measure if SIMPLEC or the grid changes); the printed
    ratio is SIMPLEC's time over the coupled one's (times are noisy, the 120:1 work is
    not)."""
    import re
    import fipymodel as fm
    text = run("benchmark_steady.py", "--n", "20", "--simple-n", "20", "--scenes", "funnel-newtonian")
    rows = {}
    for line in text.splitlines():
        f = line.split()
        if len(f) == 13 and f[0] == "funnel-newtonian" and f[3] in ("coupled", "simplec"):
            rows[f[3]] = {"n": int(f[1]), "cells": int(f[2]), "its": int(f[5]),
                          "wall": float(f[6]), "reason": f[12]}
    assert set(rows) == {"coupled", "simplec"}
    cells = fm.Model(fm.scene("funnel-newtonian", n=20)).grid.number_of_cells
    for r in rows.values():
        assert r["n"] == 20 and r["cells"] == cells and r["reason"] == "converged"
    assert rows["coupled"]["its"] == 1 and rows["simplec"]["its"] == 120
    # the printed ratio is the two printed times' (no timed assertion: warm, both take
    # 0.13 s at n = 20, old code and new; in fresh processes the ratio was 2.9, then 1.0)
    ratio = float(re.search(r"ratio\s+([\d.]+)x", text).group(1))
    assert ratio == pytest.approx(rows["simplec"]["wall"] / rows["coupled"]["wall"], rel=0.05)


def test_benchmark_overhead_smoke():
    """The overhead benchmark runs both versions (the baseline: this checkout's HEAD) and
    prints its table: every row with two times and a ratio, the overhead the command's
    time less the solve's; no timed assertion (times are noisy)."""
    text = run("benchmark_overhead.py", "--n", "10", "--repeat", "1", "--baseline", "HEAD")
    rows = {}
    for line in text.splitlines():
        f = line.split()
        if len(f) == 4 and f[0] in ("command", "solve", "overhead", "startup", "import",
                                    "model", "dataset", "derived", "file", "summary", "exit"):
            rows[f[0]] = (float(f[1]), float(f[2]))
    assert len(rows) == 11, text
    for old, new in (rows["command"], rows["solve"]):
        assert old > 0 and new > 0
    for version in (0, 1):
        assert rows["overhead"][version] == pytest.approx(
            rows["command"][version] - rows["solve"][version], abs=2e-3)
    assert "overhead_ratio=" in text.splitlines()[-1]


def test_calibration_quick(tmp_path):
    """Three pairs at n = 20: every case solved and scored, a choice per reading of lam."""
    import json
    text = run("calibrate_viscosity.py", "--quick", "--out-dir", str(tmp_path))
    summary = json.loads((tmp_path / "calibration.json").read_text())
    assert summary["cases"] == 3 * 2 * 3 and summary["law"] == "exponential"
    for law in ("exponential", "exponential-width"):
        assert 1 in summary[law]["statements_held"]          # symmetry holds at any grid
        assert f"law={law}" in text
    for name in ("calibration.nc", "constant.nc"):
        assert_cf_clean(tmp_path / name)
    table = (tmp_path / "calibration.md").read_text()
    assert table.count("| exponential") == 6 and (tmp_path / "calibration.png").stat().st_size > 0


def test_micropolar_kappa_quick(tmp_path):
    """kappa / eta0 = 0 ... 3 at a fixed micropolar length (n = 20; measured outflow
    0.2606 -> 0.2096, outlet J 6.79 -> 5.59): micro-rotation slows the flow and the
    slower medium leaves more ground."""
    text = run("micropolar_kappa.py", "--quick", "--out-dir", str(tmp_path))
    rows = [dict(item.split("=") for item in line.split()[1:])
            for line in text.splitlines() if line.startswith("RESULT ")]
    outflow = [float(r["outflow"]) for r in rows]
    J = [float(r["outlet_J"]) for r in rows]
    assert len(rows) == 5 and all(np.diff(outflow) < 0) and all(np.diff(J) < 0)
    assert outflow[-1] < 0.85 * outflow[0]
    assert (tmp_path / "kappa_n20.nc").is_file() and (tmp_path / "kappa_n20.png").is_file()
    assert_cf_clean(tmp_path / "kappa_n20.nc")


@pytest.mark.slow      # 13 s
def test_thermal_study_quick(tmp_path):
    """paper-thermal at n = 20, beta in {0, 3}, Ec in {1.35e-3, 1} (measured: outflow
    0.2606 at beta = 0 for both Ec; beta = 3: 0.2611 at the realistic Ec (+0.2 %), 0.4198
    at Ec = 1 (+61 %, n = 100: +64 %), outlet J 6.79 -> 9.73, max T 1.42 -> 0.59):
    heating thins the medium only where T = O(1); the faster flow leaves it less ground."""
    text = run("thermal_study.py", "--quick", "--out-dir", str(tmp_path))
    rows = {(float(r["beta"]), float(r["Ec"])): r for r in
            (dict(item.split("=") for item in line.split()[1:])
             for line in text.splitlines() if line.startswith("RESULT "))}
    assert len(rows) == 4 and all(r["reason"] == "converged" for r in rows.values())
    q = {k: float(r["outflow_rate"]) for k, r in rows.items()}
    J = {k: float(r["outlet_J"]) for k, r in rows.items()}
    # beta = 0 is one-way: the flow does not see T, and T is linear in Ec (Ec Phi)
    assert q[0, 1.0] == pytest.approx(q[0, 1.35e-3], rel=1e-9)
    T_ratio = float(rows[0, 1.0]["outlet_mean_T"]) / float(rows[0, 1.35e-3]["outlet_mean_T"])
    assert T_ratio == pytest.approx(1 / 1.35e-3, rel=1e-5)
    assert abs(q[3, 1.35e-3] / q[0, 1.35e-3] - 1) < 5e-3       # mK: +0.2 %
    assert q[3, 1.0] > 1.4 * q[0, 1.0] and J[3, 1.0] > 1.25 * J[0, 1.0]   # 1.61x, 1.43x
    assert float(rows[3, 1.0]["max_T"]) < float(rows[0, 1.0]["max_T"])
    ds = xr.load_dataset(tmp_path / "thermal_n20.nc")
    assert ds["outflow_rate"].dims == ("beta", "Ec") and (tmp_path / "thermal_n20.png").is_file()
    assert_cf_clean(tmp_path / "thermal_n20.nc")


def test_thermal_study_names_the_stop(monkeypatch):
    """A case above a fold is kept with the solver's reason, read from its message."""
    monkeypatch.syspath_prepend(str(STUDIES))
    import thermal_study
    from fipymodel.solvers.thermal_fold import NoSteadyStateError
    stop = NoSteadyStateError(7, {"energy": 0.1}, requested=2.0, last_converged=1.1,
                              first_failed=1.1005)
    assert thermal_study.stop_reason(str(stop)) == "no-steady-state"
    assert thermal_study.stop_reason("") == "" and thermal_study.stop_reason("KeyError: x") == "error"


@pytest.mark.slow      # 35 s: three paper-startup marches at n = 20
def test_transient_time_error_quick(tmp_path):
    """The transient rows of the error-against-run-time table: halving every step lowers
    each snapshot's error against the dt/4 reference (measured at n = 20: 2.3e-1 -> 5.7e-2
    at t = 0.00105, 5.1e-7 -> 3.9e-7 at t = 105), and the late snapshots' time error is
    small (the flow has settled: < 1e-5)."""
    out = tmp_path / "tte.nc"
    stdout = run("transient_time_error.py", "--quick", "--out", str(out))
    assert "RESULT scale=1 n=20" in stdout
    assert_cf_clean(out)
    ds = xr.open_dataset(out)
    assert list(ds.scale.values) == [1.0, 0.5, 0.25]
    err = ds["error"].values
    assert np.all(err[0] > err[1]) and np.isnan(err[2]).all()
    assert np.all(err[0][ds.time.values >= 105] < 1e-5)
    assert np.all(ds.steps.values[:-1] < ds.steps.values[1:])


def test_cone_vs_plane_quick(tmp_path):
    """paper against cone-crusher at n = 20 (measured: outflow 0.2606 per depth against
    0.0348 for the full turn; mean outlet speed 0.651 against 0.277; residence time 3.43
    against 18.9; outlet J 6.82 against 1.25; dead-zone share 6.1 % against 3.3 %, which
    n = 100 turns round, 6.8 % against 8.5 %: the slow band along the walls is two cells
    wide at n = 20, so only its bounds are asserted): the cone, converging in two
    directions, holds the medium longer and grinds it further."""
    text = run("cone_vs_plane.py", "--quick", "--out-dir", str(tmp_path))
    rows = {r["geometry"]: {k: float(v) for k, v in r.items() if k != "geometry"} for r in
            (dict(item.split("=") for item in line.split()[1:])
             for line in text.splitlines() if line.startswith("RESULT "))}
    plane, cone = rows["plane"], rows["axisymmetric"]
    assert cone["outlet_speed"] < 0.6 * plane["outlet_speed"]
    assert cone["residence_time"] > 3 * plane["residence_time"]
    assert 1.0 <= cone["outlet_J"] < 0.5 * plane["outlet_J"]
    assert 0 < cone["dead_fraction"] < 0.2 and 0 < plane["dead_fraction"] < 0.2
    assert "| quantity | plane (paper) | cone (cone-crusher) | cone / plane |" in text
    assert (tmp_path / "cone_vs_plane_n20.png").is_file()
    assert_cf_clean(tmp_path / "cone_vs_plane_n20.nc")


def test_compaction_study_quick(tmp_path):
    """paper-compressible at n = 20, K in {10, 1e3}, delta in {0, 0.5} (measured: K = 1e3,
    delta = 0 is the incompressible answer to 2.6e-4 in the mass outflow; delta = 0.5 packs
    the ground medium to an outlet density 1.33 and, heavier, discharges 1.49 times the mass
    and 1.12 times the volume; K = 10 compacts by pressure alone to 1.013)."""
    text = run("compaction_study.py", "--quick", "--out-dir", str(tmp_path))
    rows = {(r["K"], r["delta"]): {k: float(v) for k, v in r.items() if k not in ("K", "delta")}
            for r in (dict(item.split("=") for item in line.split()[1:])
                      for line in text.splitlines() if line.startswith("RESULT "))}
    stiff, packed, soft, ref = rows["1000", "0"], rows["1000", "0.5"], rows["10", "0"], rows["inf", "0"]
    assert stiff["mass_outflow_rate"] == pytest.approx(ref["mass_outflow_rate"], rel=1e-3)
    assert packed["outlet_density"] > 1.25 and packed["mass_outflow_rate"] > 1.3 * ref["mass_outflow_rate"]
    assert 1.005 < soft["outlet_density"] < 1.05
    ds = xr.load_dataset(tmp_path / "compaction_n20.nc")
    assert ds["outlet_density"].dims == ("K", "delta") and (tmp_path / "compaction_n20.png").is_file()
    assert_cf_clean(tmp_path / "compaction_n20.nc")


def test_every_mutant_of_the_mutation_study_matches_its_file_once():
    """The study refuses to run while a planted bug's original text is missing or
    repeated (a refactor moved it): --list checks them all without running tests."""
    out = run("mutation_study.py", "--list", timeout=120)
    assert "every original text occurs exactly once in its file" in out
