"""Benchmark of the steady solvers: wall time, peak memory, time split, iterations.

Run on demand (not in the test suite):

    python studies/benchmark_steady.py                 # n = 50, 100, 200
    python studies/benchmark_steady.py --n 50 100 200 400 --simple-n 50 100

Each case runs in a fresh process so its peak memory (ru_maxrss) is its own.
The coupled path (Newton + grid sequencing, the default) is compared with
plain SIMPLEC on the same scene, measured in the same run; the growth
exponent of wall time against the number of cells is fitted over the coupled
runs of each scene.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import resource
import time

import numpy as np


def _case(scene_name: str, n: int, solver: str, linear_solver: str, queue):
    import fipymodel as fm
    sc = fm.scene(scene_name, n=n, solver=solver, linear_solver=linear_solver,
                  max_iterations=200 if solver == "coupled" else 100000)
    t0 = time.perf_counter()
    model = fm.Model(sc)
    state, info = fm.solve_steady(model)
    wall = time.perf_counter() - t0
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    queue.put({"scene": scene_name, "n": n, "cells": model.grid.number_of_cells,
               "solver": solver, "linear": info.get("linear_backend", "-"),
               "reason": info["reason"], "iterations": info["iterations"],
               "coarse": info.get("coarse_iterations", []), "wall_s": wall,
               "solve_s": info["wall_time_s"], "assembly_s": info["time_assembly_s"],
               "linear_s": info["time_linear_s"], "J_s": info["time_microinertia_s"],
               "coarse_s": info.get("time_coarse_levels_s", 0.0), "peak_MB": peak_mb})


def run_case(*args) -> dict:
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_case, args=(*args, q))
    p.start()
    out = q.get()
    p.join()
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, nargs="+", default=[50, 100, 200])
    ap.add_argument("--simple-n", type=int, nargs="*", default=[50, 100],
                    help="grids on which plain SIMPLEC is timed as the baseline")
    ap.add_argument("--scenes", nargs="+", default=["funnel-newtonian", "paper"])
    ap.add_argument("--linear", default="auto", help="linear_solver of the coupled runs")
    args = ap.parse_args(argv)
    rows = []
    head = (f"{'scene':<17}{'n':>5}{'cells':>7} {'solver':<8}{'lin':<8}{'its':>5}"
            f"{'wall s':>9}{'asm s':>7}{'lin s':>8}{'J s':>6}{'coarse s':>9}{'peak MB':>9}  reason")
    print(head)
    for scene in args.scenes:
        for n in args.n:
            for solver in ["coupled"] + (["simplec"] if n in args.simple_n else []):
                if solver == "simplec" and scene == "paper" and n > 50:
                    continue     # hours: SIMPLE re-assembles FiPy terms every sweep
                r = run_case(scene, n, solver, args.linear if solver == "coupled" else "superlu")
                rows.append(r)
                print(f"{r['scene']:<17}{r['n']:>5}{r['cells']:>7} {r['solver']:<8}{r['linear']:<8}"
                      f"{r['iterations']:>5}{r['wall_s']:>9.3f}{r['assembly_s']:>7.2f}"
                      f"{r['linear_s']:>8.2f}{r['J_s']:>6.2f}{r['coarse_s']:>9.2f}"
                      f"{r['peak_MB']:>9.0f}  {r['reason']}", flush=True)
    print("\nspeed-up of the coupled path over plain SIMPLEC (same run):")
    for r in rows:
        if r["solver"] == "simplec":
            c = next(x for x in rows if x["solver"] == "coupled" and x["scene"] == r["scene"]
                     and x["n"] == r["n"])
            print(f"  {r['scene']:<17} n={r['n']:<4} SIMPLEC {r['wall_s']:8.2f} s "
                  f"({r['iterations']} sweeps)  coupled {c['wall_s']:7.2f} s  "
                  f"ratio {r['wall_s'] / c['wall_s']:6.1f}x")
    print("\nfitted growth exponent of coupled wall time vs cells (t ~ cells^k):")
    for scene in args.scenes:
        pts = [(r["cells"], r["wall_s"]) for r in rows if r["scene"] == scene and r["solver"] == "coupled"]
        if len(pts) >= 2:
            k = np.polyfit(np.log([p[0] for p in pts]), np.log([p[1] for p in pts]), 1)[0]
            print(f"  {scene:<17} k = {k:.2f}")


if __name__ == "__main__":
    main()
