"""What ``fipymodel run`` leaves out of its process (sympy for built-in laws, matplotlib,
dask, scipy.interpolate: grid sequencing interpolates by numpy), and a transient's snapshot Datasets made once each, not at every snapshot."""

import json
import subprocess
import sys

import xarray as xr

import fipymodel as fm
import fipymodel.output.dataset as dataset
import fipymodel.runner as runner
from fipymodel.output.checkpoint import checkpoint_dataset

#: what a run of the paper scene must not import
LEFT_OUT = ("sympy", "matplotlib", "dask", "scipy.interpolate")


def _run_in_own_process(tmp_path, *words) -> dict:
    """``fipymodel run WORDS`` as the console script runs it (``main()`` reading
    sys.argv), in a fresh process: {module: imported} for LEFT_OUT."""
    code = ("import json, sys\n"
            f"sys.argv = ['fipymodel', 'run', *{list(words)!r}, '--quiet']\n"
            "import fipymodel.cli as cli\n"
            "code = cli.main()\n"
            f"print(json.dumps({{m: sys.modules.get(m) is not None for m in {LEFT_OUT!r}}}))\n"
            "sys.exit(code)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=tmp_path, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_a_run_of_builtin_laws_imports_none_of_what_it_leaves_out(tmp_path):
    # n = 50: grid sequencing starts it from n = 25, interpolated
    imported = _run_in_own_process(tmp_path, "paper", "--n", "50", "--out", "p.nc")
    assert imported == {m: False for m in LEFT_OUT}
    assert (tmp_path / "p.nc").is_file()


def test_a_run_of_a_law_text_imports_sympy_only(tmp_path):
    imported = _run_in_own_process(tmp_path, "paper", "--n", "10", "--set",
                                   "viscosity=eta0 + eta_star*exp(-lam*J)", "--out", "p.nc")
    assert imported == {m: m == "sympy" for m in LEFT_OUT}


def test_each_snapshot_dataset_is_made_once_and_the_result_is_unchanged(tmp_path, monkeypatch):
    made, calls = [], []
    make = dataset._dataset
    monkeypatch.setattr(dataset, "_dataset", lambda *a, **k: made.append(1) or make(*a, **k))

    def recording(model, checkpoint, *args):
        calls.append((model, checkpoint, args[:2]))
        return checkpoint_dataset(model, checkpoint, *args)

    monkeypatch.setattr(runner, "checkpoint_dataset", recording)
    sc = fm.scene("paper-startup", n=10, dt=0.01, adaptive_dt=False, t_end=0.04,
                  snapshots=(0.01, 0.02, 0.03, 0.04))
    ds = fm.solve(sc, out=tmp_path / "startup.nc")
    assert ds.sizes["time"] == 4 and len(calls) == 4
    assert len(made) == 4                      # not 1 + 2 + 3 + 4
    # the result equals the one made from the last checkpoint afresh (as before the cache)
    model, checkpoint, args = calls[-1]
    monkeypatch.setattr(dataset, "_dataset", make)
    again = checkpoint_dataset(model, checkpoint, *args)
    for result in (ds, again):                 # when each was made
        result.attrs.pop("date_created")
        result.attrs.pop("history")
    xr.testing.assert_identical(ds, again)
