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


@pytest.mark.slow      # 111 s: the default run must stay under 10 minutes (--runslow)
def test_stability_quick(tmp_path):
    out = tmp_path / "stability.md"
    text = run("stability_extremes.py", "--quick", "--out", str(out))
    table = out.read_text()
    assert "FAILED-CHECK" not in table
    assert table.count("| yes |") >= 15 and table.count("| rejected |") == 4
    assert "paper (reference)" in text


def test_benchmark_smoke():
    """The benchmark's table, parsed: both solvers converge on the grid the scene builds;
    the Stokes funnel is linear, so Newton needs exactly one iteration, and SIMPLEC takes
    120 sweeps (deterministic: re-measure if SIMPLEC or the grid changes); the printed
    ratio is SIMPLEC's time over the coupled one's (times are noisy, the 120:1 work is
    not: measured 2.9x)."""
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
    ratio = float(re.search(r"ratio\s+([\d.]+)x", text).group(1))
    assert ratio == pytest.approx(rows["simplec"]["wall"] / rows["coupled"]["wall"], rel=0.05)
    assert ratio > 1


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
