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
