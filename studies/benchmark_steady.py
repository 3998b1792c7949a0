"""Benchmark of the steady solvers, old code against new, side by side in one run.

Run on demand (not in the test suite), from anywhere inside the repository:

    python studies/benchmark_steady.py                   # funnel-newtonian n = 100, paper n = 100, 200
    python studies/benchmark_steady.py --memory-n 400    # adds the paper n = 400 memory case (~2 min a run)
    python studies/benchmark_steady.py --scenes paper --n 30 --repeat 3 --baseline 74b5efd

The baseline revision's package (``git archive REV fipymodel``) is extracted
into a temporary directory. Every case runs in fresh spawned processes,
alternately old (fipymodel imported from that directory) and new (the
installed code of this checkout), ``--repeat K`` times each; the minimum wall
time and peak memory (ru_maxrss) over the repeats are kept. Only the public
API both versions share is used: ``fm.scene`` and ``fm.solve``.

Printed: a table per case (cells, wall time and peak memory old/new with their
ratios, iterations and reason old/new, largest relative field difference
max|new - old| / max|old| over vx, vy, p, J), the time split old/new, one
``RESULT`` line per case for grep, and a verdict against the 10 % criterion of
issue 11 (speed on every case, memory on every case; the criterion asks memory
at n = 400). ``--solver simplec`` times plain SIMPLEC old against new.

``--pair A B [--n N]`` times two scenes of the new code against each other
(alternately, ``--repeat`` times, minimum kept; no baseline): issue 13 asks
``paper-micropolar`` n = 200 within 2x of ``paper`` n = 200
(``python studies/benchmark_steady.py --pair paper-micropolar paper --n 200``).

``--simple-n N ...`` adds, for the new code alone, the coupled path against
plain SIMPLEC on the same scenes and grids (a row per solver and the speed-up
``ratio Nx`` of SIMPLEC's time over the coupled one's).
"""

from __future__ import annotations

import argparse
import compileall
import multiprocessing as mp
import resource
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

DEFAULT_CASES = [("funnel-newtonian", 100), ("paper", 100), ("paper", 200)]
FIELDS = ("vx", "vy", "p", "J")
TOLERANCE = 0.10     # issue 11: old and new within 10 %


def _case(scene_name: str, n: int, solver: str, linear_solver: str,
          code_root: str, baseline: bool) -> dict:
    """Solve one case in this (fresh) process and return its measurements.

    Parameters
    ----------
    scene_name, n, solver, linear_solver
        Passed to ``fm.scene``.
    code_root
        Directory the imported ``fipymodel`` must lie under.
    baseline
        If true, import ``fipymodel`` from ``code_root`` (put first on sys.path).
    """
    if baseline:
        sys.path.insert(0, code_root)
    import fipymodel as fm
    assert Path(fm.__file__).resolve().is_relative_to(Path(code_root).resolve()), \
        f"fipymodel imported from {fm.__file__}, expected under {code_root}"
    changes = {"max_iterations": 100000} if solver == "simplec" else {}
    sc = fm.scene(scene_name, n=n, solver=solver, linear_solver=linear_solver, **changes)
    return solve_record(fm, sc)


def solve_record(fm, scene) -> dict:
    """Solve ``scene`` with the module ``fm`` (either version's ``fipymodel``): wall
    time, this process's peak memory, iterations, the time split and the fields."""
    t0 = time.perf_counter()
    ds = fm.solve(scene)
    wall = time.perf_counter() - t0
    a = ds.attrs
    coarse = a.get("coarse_iterations")
    return {"wall_s": wall, "peak_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "cells": int(a["number_of_cells"]), "iterations": int(a["iterations"]),
            "reason": str(a["reason"]), "linear": str(a.get("linear_backend", "-")),
            "coarse": [] if coarse is None else [int(c) for c in np.atleast_1d(coarse)],
            "assembly_s": float(a["time_assembly_s"]), "linear_s": float(a["time_linear_s"]),
            "J_s": float(a.get("time_microinertia_s", 0.0)),
            "coarse_s": float(a.get("time_coarse_levels_s", 0.0)),
            "krylov": int(a.get("linear_krylov_iterations", 0)),
            "setups": int(a.get("linear_factorizations", 0)),
            "fallbacks": int(a.get("gmres_fallbacks", 0)),
            "fields": {f: ds[f].values for f in FIELDS if f in ds}}


def in_fresh_process(function, *args) -> dict:
    """``function(*args)`` in a fresh spawned process (its own ru_maxrss)."""
    with ProcessPoolExecutor(max_workers=1, mp_context=mp.get_context("spawn")) as pool:
        return pool.submit(function, *args).result()


def run_case(*args) -> dict:
    """Run :func:`_case` in a fresh spawned process."""
    return in_fresh_process(_case, *args)


def field_difference(old: np.ndarray, new: np.ndarray) -> float:
    """max |new - old| / max |old| over cells in the medium; inf if the NaN cells differ."""
    if old.shape != new.shape or not np.array_equal(np.isnan(old), np.isnan(new)):
        return np.inf
    scale = np.nanmax(np.abs(old))
    diff = np.nanmax(np.abs(new - old))
    return float(diff / scale) if scale > 0 else float(diff)


def best(runs: list[dict]) -> dict:
    """The first run, with the minimum wall time and peak memory over ``runs``."""
    return {**runs[0], "wall_s": min(r["wall_s"] for r in runs),
            "peak_MB": min(r["peak_MB"] for r in runs)}


def verdict(ratio: float, worse: str) -> str:
    """'within 10 %' or e.g. 'SLOWER by 12.3 %' for a new/old ratio."""
    return "within 10 %" if ratio <= 1 + TOLERANCE else f"{worse} by {100 * (ratio - 1):.1f} %"


def git(root: Path, *args: str) -> str:
    """Output of ``git -C root args``."""
    return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True,
                          check=True).stdout.strip()


def extract_baseline(root: Path, rev: str, into: str) -> None:
    """Extract (and byte-compile) the ``fipymodel`` package of revision ``rev`` into ``into``."""
    archive = subprocess.run(["git", "-C", str(root), "archive", rev, "fipymodel"],
                             capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", into], input=archive, check=True)
    compileall.compile_dir(into, quiet=1)


def cases(args: argparse.Namespace) -> list[tuple[str, int, bool]]:
    """(scene, n, memory case) triples from the command line."""
    if args.scenes is None and args.n is None:
        chosen = DEFAULT_CASES
    else:
        chosen = [(s, n) for s in (args.scenes or ["funnel-newtonian", "paper"])
                  for n in (args.n or [100, 200])]
    memory = [("paper", args.memory_n)] if args.memory_n else []
    return [(s, n, False) for s, n in chosen] + [(s, n, True) for s, n in memory]


def report(scene: str, n: int, old: dict, new: dict) -> None:
    """Print the table row, the time split and the RESULT line of one case."""
    wall_ratio = new["wall_s"] / old["wall_s"]
    mem_ratio = new["peak_MB"] / old["peak_MB"]
    diffs = {f: field_difference(old["fields"][f], new["fields"].get(f, np.array([])))
             for f in old["fields"]}
    worst = max(diffs, key=diffs.get)
    its = f"{old['iterations']}/{new['iterations']}"
    reasons = old["reason"] if old["reason"] == new["reason"] else f"{old['reason']}/{new['reason']}"
    print(f"{scene:<17}{n:>5}{new['cells']:>7}{old['wall_s']:>9.2f}{new['wall_s']:>9.2f}"
          f"{wall_ratio:>7.3f}{old['peak_MB']:>8.0f}{new['peak_MB']:>8.0f}{mem_ratio:>7.3f}"
          f"{its:>9}  {reasons:<12}{diffs[worst]:>9.1e} ({worst})", flush=True)
    split = "  ".join(f"{k.removesuffix('_s')} {old[k]:.2f}/{new[k]:.2f}"
                      for k in ("assembly_s", "linear_s", "J_s"))
    print(f"{'':<22}time split old/new s: {split}  linear {old['linear']}/{new['linear']}"
          f"  coarse its {old['coarse']}/{new['coarse']}")
    print(f"RESULT scene={scene} n={n} cells={new['cells']} old_wall_s={old['wall_s']:.3f} "
          f"new_wall_s={new['wall_s']:.3f} wall_ratio={wall_ratio:.3f} "
          f"old_peak_MB={old['peak_MB']:.0f} new_peak_MB={new['peak_MB']:.0f} "
          f"mem_ratio={mem_ratio:.3f} iterations={its} reason={old['reason']}/{new['reason']} "
          + " ".join(f"diff_{f}={d:.2e}" for f, d in diffs.items())
          + f" | speed: {verdict(wall_ratio, 'SLOWER')} | memory: {verdict(mem_ratio, 'MORE MEMORY')}",
          flush=True)


def solver_comparison(scenes: list[str], ns: list[int], linear: str, root: str) -> None:
    """The new code's coupled path against plain SIMPLEC, same scenes and grids."""
    print(f"\n{'scene':<17}{'n':>5}{'cells':>7} {'solver':<8}{'lin':<8}{'its':>5}{'wall s':>9}"
          f"{'asm s':>7}{'lin s':>8}{'J s':>6}{'coarse s':>9}{'peak MB':>9}  reason")
    for scene in scenes:
        for n in ns:
            rows = {}
            for solver in ("coupled", "simplec"):
                r = run_case(scene, n, solver, linear if solver == "coupled" else "superlu",
                             root, False)
                rows[solver] = r
                print(f"{scene:<17}{n:>5}{r['cells']:>7} {solver:<8}{r['linear']:<8}"
                      f"{r['iterations']:>5}{r['wall_s']:>9.3f}{r['assembly_s']:>7.2f}"
                      f"{r['linear_s']:>8.2f}{r['J_s']:>6.2f}{r['coarse_s']:>9.2f}"
                      f"{r['peak_MB']:>9.0f}  {r['reason']}", flush=True)
            s, c = rows["simplec"], rows["coupled"]
            print(f"  {scene:<17} n={n:<4} SIMPLEC {s['wall_s']:8.2f} s ({s['iterations']} sweeps)"
                  f"  coupled {c['wall_s']:7.2f} s  ratio {s['wall_s'] / c['wall_s']:6.1f}x")


#: issue 13: the micropolar scene within this factor of its kappa = 0 scene
PAIR_LIMIT = 2.0


def scene_pair(scenes: list[str], ns: list[int], repeat: int, linear: str, root: str) -> None:
    """Two scenes of the new code, alternately: wall time, memory and their ratio."""
    first, second = scenes
    print(f"{'scene':<17}{'n':>5}{'cells':>7}{'its':>5}{'wall s':>9}{'asm s':>7}{'lin s':>8}"
          f"{'peak MB':>9}  reason")
    for n in ns:
        runs: dict[str, list[dict]] = {first: [], second: []}
        for _ in range(repeat):
            for scene in scenes:
                runs[scene].append(run_case(scene, n, "coupled", linear, root, False))
        kept = {scene: best(r) for scene, r in runs.items()}
        for scene, r in kept.items():
            print(f"{scene:<17}{n:>5}{r['cells']:>7}{r['iterations']:>5}{r['wall_s']:>9.3f}"
                  f"{r['assembly_s']:>7.2f}{r['linear_s']:>8.2f}{r['peak_MB']:>9.0f}  "
                  f"{r['reason']}", flush=True)
        ratio = kept[first]["wall_s"] / kept[second]["wall_s"]
        mem = kept[first]["peak_MB"] / kept[second]["peak_MB"]
        within = "within" if ratio <= PAIR_LIMIT else "NOT within"
        print(f"RESULT pair {first}/{second} n={n} wall_ratio={ratio:.3f} mem_ratio={mem:.3f} "
              f"| {within} {PAIR_LIMIT:g}x", flush=True)


def main(argv: list[str] | None = None) -> None:
    """Run the old/new comparison given on the command line (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--baseline", default="74b5efd", metavar="REV",
                    help="git revision of the old code (default: %(default)s)")
    ap.add_argument("--scenes", nargs="+", help="scenes (with --n: all combinations)")
    ap.add_argument("--n", type=int, nargs="+", help="grid sizes (default cases: "
                    + ", ".join(f"{s} n={n}" for s, n in DEFAULT_CASES) + ")")
    ap.add_argument("--memory-n", type=int, metavar="N",
                    help="add the paper memory case at n = N (e.g. 400; run once per version)")
    ap.add_argument("--repeat", type=int, default=1, metavar="K",
                    help="runs per version and case, alternating old/new; minimum kept")
    ap.add_argument("--solver", default="coupled", choices=["coupled", "simplec"])
    ap.add_argument("--linear", default="auto", help="linear_solver of the scene")
    ap.add_argument("--simple-n", type=int, nargs="*", default=[], metavar="N",
                    help="also time the new code's coupled path against SIMPLEC on these grids")
    ap.add_argument("--pair", nargs=2, metavar=("A", "B"),
                    help="time scene A against scene B (new code only; --n, default 200)")
    args = ap.parse_args(argv)
    root = Path(git(Path(__file__).resolve().parent, "rev-parse", "--show-toplevel"))
    if args.pair:
        scene_pair(args.pair, args.n or [200], args.repeat, args.linear, str(root))
        return
    rev = git(root, "rev-parse", "--short", args.baseline)
    dirty = " + uncommitted changes" if git(root, "status", "--porcelain", "fipymodel") else ""
    print(f"old: {args.baseline} ({rev})   new: {root} at {git(root, 'rev-parse', '--short', 'HEAD')}"
          f"{dirty}   solver {args.solver}, linear {args.linear}, repeat {args.repeat}")
    print(f"{'scene':<17}{'n':>5}{'cells':>7}{'old s':>9}{'new s':>9}{'ratio':>7}"
          f"{'old MB':>8}{'new MB':>8}{'ratio':>7}{'its o/n':>9}  {'reason':<12}{'max rel diff':>14}")
    with tempfile.TemporaryDirectory(prefix="fipymodel-baseline-") as tmp:
        extract_baseline(root, args.baseline, tmp)
        for scene, n, memory in cases(args):
            runs: dict[bool, list[dict]] = {True: [], False: []}
            for _ in range(1 if memory else args.repeat):
                for baseline in (True, False):
                    runs[baseline].append(run_case(scene, n, args.solver, args.linear,
                                                   tmp if baseline else str(root), baseline))
            report(scene, n, best(runs[True]), best(runs[False]))
    if args.simple_n:
        solver_comparison(args.scenes or ["funnel-newtonian", "paper"], args.simple_n,
                          args.linear, str(root))


if __name__ == "__main__":
    main()
