"""Old against new balance code, side by side in one run: the same scenes solved by
the code of a baseline commit and by the work tree, their wall times, Newton
iterations and the largest field difference.

Command (from the repository root, in the project's venv)::

    python studies/benchmark_balances.py                     # baseline: HEAD
    python studies/benchmark_balances.py --baseline <commit> --n 50 --repeat 3

The baseline's package is exported with ``git archive <commit> fipymodel`` into a
temporary folder and run in a subprocess with ``PYTHONPATH`` set to it; the new
code runs the same script from the work tree.  Each scene is solved ``--repeat``
times per side (the best wall time counts), alternating old and new so machine
noise falls on both.  Printed: per scene, old and new seconds, their ratio,
iterations, and max |new - old| / max |old| over every unknown field.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: name -> scene changes; a declared field beside the J equation exercises both users
#: of the scalar-transport base
SCENES = {
    "paper": {},
    "channel-tvd": {"scheme": "tvd", "p0": 1.0, "grinding": "compression-only",
                    "viscosity": "constant", "eta0": 1.0},
    "paper-startup": {"t_end": 0.05, "snapshots": [0.05]},
    "paper-fines": {"fields": {"c": {"source": "-k * c", "inlet": "1", "parameters": {"k": 2.0}}}},
    "paper-thermal": {},
    "paper-thermal-tvd": {"thermal_scheme": "tvd"},
    "paper-micropolar-thermal": {"energy": True},
    "paper-micropolar": {},
    "startup-micropolar": {"t_end": 0.02, "snapshots": [0.01, 0.02], "kappa": 0.01,
                           "gamma": 9e-6, "s": 4e-6},
    "channel-micropolar-walls": {"spin_walls": "half-vorticity"},
}

#: what one side runs: solve the scene, print its fields' file, time and iterations
CHILD = r"""
import json, sys, time
import numpy as np
import fipymodel as fm
spec = json.loads(sys.argv[1])
name = spec.pop("name"); out = spec.pop("out")
base = {"channel-tvd": "channel", "paper-fines": "paper", "paper-thermal-tvd": "paper-thermal",
        "paper-micropolar-thermal": "paper-micropolar", "startup-micropolar": "paper-startup",
        "channel-micropolar-walls": "channel-micropolar"}.get(name, name)
scene = fm.scene(base, **spec)       # outside the timing: it loads the package's API
t0 = time.perf_counter()
ds = fm.solve(scene)
seconds = time.perf_counter() - t0
fields = {k: np.asarray(ds[k].values).tolist() for k in ("vx", "vy", "p", "J", "c", "T", "omega") if k in ds}
json.dump({"seconds": seconds, "iterations": int(ds.attrs.get("iterations", -1)),
           "fields": fields}, open(out, "w"))
"""


def export(commit: str, dest: Path) -> Path:
    """The baseline's package under ``dest``."""
    archive = subprocess.run(["git", "archive", commit, "fipymodel"], cwd=ROOT, check=True,
                             capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return dest


def run_side(path: Path, name: str, changes: dict, n: int, out: Path) -> dict:
    spec = {"name": name, "n": n, "out": str(out), **changes}
    env = dict(os.environ, PYTHONPATH=str(path), MPLBACKEND="Agg")
    subprocess.run([sys.executable, "-c", CHILD, json.dumps(spec)], cwd=path, env=env,
                   check=True)
    return json.loads(out.read_text())


def difference(old: dict, new: dict) -> float:
    import numpy as np
    worst = 0.0
    speed = max(np.nanmax(np.abs(np.asarray(old["fields"][k], float))) for k in ("vx", "vy"))
    for k, a in old["fields"].items():
        a, b = np.asarray(a, float), np.asarray(new["fields"][k], float)
        # velocity components against the speed, p against the pressure scale 1: a
        # component or pressure that is zero but for rounding has no scale of its own
        scale = (speed if k in ("vx", "vy") else max(np.nanmax(np.abs(a)), 1.0) if k == "p"
                 else max(np.nanmax(np.abs(a)), 1e-300))
        worst = max(worst, float(np.nanmax(np.abs(b - a)) / scale))
    return worst


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--baseline", default="HEAD", help="commit of the old code")
    ap.add_argument("--n", type=int, default=50)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--scenes", default=",".join(SCENES))
    args = ap.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory(prefix="fipymodel-baseline-") as tmp:
        old_path = export(args.baseline, Path(tmp))
        for name in args.scenes.split(","):
            changes = SCENES[name]
            best = {"old": None, "new": None}
            for _ in range(args.repeat):
                for side, path in (("old", old_path), ("new", ROOT)):
                    r = run_side(path, name, changes, args.n, Path(tmp) / f"{side}.json")
                    if best[side] is None or r["seconds"] < best[side]["seconds"]:
                        best[side] = r
            old, new = best["old"], best["new"]
            rows.append((name, old["seconds"], new["seconds"], old["iterations"],
                         new["iterations"], difference(old, new)))
            print(f"{name:14s} old {old['seconds']:7.2f} s  new {new['seconds']:7.2f} s  "
                  f"new/old {new['seconds'] / old['seconds']:5.2f}  iterations "
                  f"{old['iterations']} -> {new['iterations']}  max field change "
                  f"{rows[-1][-1]:.1e}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
