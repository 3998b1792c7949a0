"""Every study script runs in its quick mode (subprocess, Agg backend)."""

import os
import pathlib
import subprocess
import sys

import numpy as np
import xarray as xr

STUDIES = pathlib.Path(__file__).parents[1] / "studies"
ENV = {**os.environ, "MPLBACKEND": "Agg"}


def run(script, *args, timeout=600):
    r = subprocess.run([sys.executable, str(STUDIES / script), *args], capture_output=True,
                       text=True, env=ENV, timeout=timeout)
    assert r.returncode == 0, r.stderr[-2000:]
    return r.stdout


def test_work_precision_quick(tmp_path):
    run("work_precision.py", "--quick", "--out-dir", str(tmp_path))
    assert (tmp_path / "work_precision.png").stat().st_size > 0
    ds = xr.load_dataset(tmp_path / "work_precision.nc")
    err = ds["error"].sel(case="poiseuille/coupled").values
    assert np.all(np.isfinite(err)) and err[1] < err[0] / 3      # second order: 4x per halving
    up = ds["error"].sel(case="characteristic/upwind").values
    tvd = ds["error"].sel(case="characteristic/tvd").values
    assert np.all(tvd < up)
    # both solver paths reach the same discrete answer (measured: 3e-7 relative at n = 25)
    coupled = ds["error"].sel(case="manufactured-velocity/stokes").values[0]
    simplec = ds["error"].sel(case="manufactured-velocity/stokes-simplec").values[0]
    assert abs(simplec - coupled) < 1e-4 * coupled


def test_stability_quick(tmp_path):
    out = tmp_path / "stability.md"
    text = run("stability_extremes.py", "--quick", "--out", str(out))
    table = out.read_text()
    assert "FAILED-CHECK" not in table
    assert table.count("| yes |") >= 15 and table.count("| rejected |") == 4
    assert "paper (reference)" in text


def test_benchmark_smoke():
    text = run("benchmark_steady.py", "--n", "25", "--simple-n", "25", "--scenes", "funnel-newtonian")
    assert "converged" in text and "ratio" in text


def test_calibration_quick(tmp_path):
    """Three pairs at n = 20: every case solved and scored, a choice per reading of lam."""
    import json
    text = run("calibrate_viscosity.py", "--quick", "--out-dir", str(tmp_path))
    summary = json.loads((tmp_path / "calibration.json").read_text())
    assert summary["cases"] == 3 * 2 * 3 and summary["law"] == "exponential"
    for law in ("exponential", "exponential-width"):
        assert 1 in summary[law]["statements_held"]          # symmetry holds at any grid
        assert f"law={law}" in text
    table = (tmp_path / "calibration.md").read_text()
    assert table.count("| exponential") == 6 and (tmp_path / "calibration.png").stat().st_size > 0
