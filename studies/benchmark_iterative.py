"""Benchmark of the iterative linear path against the direct one, side by side in one run.

Run on demand (not in the test suite), from anywhere inside the repository:

    python studies/benchmark_iterative.py                       # paper n = 50, 100
    python studies/benchmark_iterative.py --n 200 --repeat 2    # issue 16 item 3: equal answers
    python studies/benchmark_iterative.py --n 800 --no-direct   # iterative only (its direct
                                                                # path would need ~15 GB)

Each case (scene, n, linear solver) runs in a fresh spawned process, the
direct path (``--direct``, default superlu) and ``linear_solver="iterative"``
alternately, ``--repeat K`` times each; the minimum wall time and peak memory
(the child's ``ru_maxrss``) are kept.  Only the public API is used
(``fm.scene``, ``fm.solve``).

Printed per n: wall time and peak memory of both paths and their ratios
iterative/direct, Newton iterations (requested grid, then the coarse levels),
Krylov iterations, preconditioner setups or factorisations (``setup``), block
GMRES fallbacks (``fb``), the time split (assembly, linear solves, coarse levels),
the largest relative field difference ``max|it - direct| / max|direct|``
over vx, vy, p, J, and a ``RESULT`` line for grep.  With ``--no-direct`` the
iterative path runs alone (no ratios, no differences).
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import resource
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

FIELDS = ("vx", "vy", "p", "J")


def _case(scene_name: str, n: int, linear_solver: str) -> dict:
    """Solve one case in this (fresh) process and return its measurements."""
    import fipymodel as fm
    sc = fm.scene(scene_name, n=n, linear_solver=linear_solver)
    t0 = time.perf_counter()
    ds = fm.solve(sc)
    wall = time.perf_counter() - t0
    a = ds.attrs
    coarse = a.get("coarse_iterations")
    return {"wall_s": wall, "peak_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "cells": int(a["number_of_cells"]), "iterations": int(a["iterations"]),
            "reason": str(a["reason"]), "linear": str(a["linear_backend"]),
            "krylov": int(a["linear_krylov_iterations"]),
            "setups": int(a["linear_factorizations"]),
            "fallbacks": int(a.get("gmres_fallbacks", 0)),
            "coarse": [] if coarse is None else [int(c) for c in np.atleast_1d(coarse)],
            "assembly_s": float(a["time_assembly_s"]), "linear_s": float(a["time_linear_s"]),
            "coarse_s": float(a.get("time_coarse_levels_s", 0.0)),
            "fields": {f: ds[f].values for f in FIELDS if f in ds}}


def run_case(*args) -> dict:
    """Run :func:`_case` in a fresh spawned process (its own ru_maxrss)."""
    with ProcessPoolExecutor(max_workers=1, mp_context=mp.get_context("spawn")) as pool:
        return pool.submit(_case, *args).result()


def field_difference(reference: np.ndarray, other: np.ndarray) -> float:
    """max |other - reference| / max |reference| over the medium's cells."""
    if reference.shape != other.shape or not np.array_equal(np.isnan(reference), np.isnan(other)):
        return np.inf
    scale = np.nanmax(np.abs(reference))
    diff = np.nanmax(np.abs(other - reference))
    return float(diff / scale) if scale > 0 else float(diff)


def best(runs: list[dict]) -> dict:
    """The first run, with the minimum wall time and peak memory over ``runs``."""
    return {**runs[0], "wall_s": min(r["wall_s"] for r in runs),
            "peak_MB": min(r["peak_MB"] for r in runs)}


def row(label: str, n: int, r: dict) -> str:
    return (f"{label:<10}{n:>5}{r['cells']:>8}{r['wall_s']:>10.2f}{r['peak_MB']:>9.0f}"
            f"{r['iterations']:>5} {str(r['coarse']):<16}{r['krylov']:>7}{r['setups']:>6}"
            f"{r['fallbacks']:>4}{r['assembly_s']:>8.2f}{r['linear_s']:>8.2f}{r['coarse_s']:>9.2f}"
            f"  {r['linear']:<10}{r['reason']}")


def main(argv: list[str] | None = None) -> None:
    """Run the comparison given on the command line (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scene", default="paper")
    ap.add_argument("--n", type=int, nargs="+", default=[50, 100], help="grid sizes")
    ap.add_argument("--direct", default="superlu", choices=["superlu", "pardiso", "auto"],
                    help="linear_solver of the direct path (default: %(default)s)")
    ap.add_argument("--repeat", type=int, default=1, metavar="K",
                    help="runs per path and n, alternating; minimum kept")
    ap.add_argument("--no-direct", action="store_true", help="run the iterative path alone")
    args = ap.parse_args(argv)
    paths = ["iterative"] if args.no_direct else [args.direct, "iterative"]
    print(f"scene {args.scene}; direct path: {args.direct}; repeat {args.repeat}")
    print(f"{'path':<10}{'n':>5}{'cells':>8}{'wall s':>10}{'peak MB':>9}{'its':>5} "
          f"{'coarse its':<16}{'krylov':>7}{'setup':>6}{'fb':>4}{'asm s':>8}{'lin s':>8}"
          f"{'coarse s':>9}  {'backend':<10}reason")
    for n in args.n:
        runs: dict[str, list[dict]] = {p: [] for p in paths}
        for _ in range(args.repeat):
            for path in paths:
                runs[path].append(run_case(args.scene, n, path))
        kept = {p: best(r) for p, r in runs.items()}
        for path in paths:
            print(row(path, n, kept[path]), flush=True)
        it = kept["iterative"]
        line = (f"RESULT scene={args.scene} n={n} cells={it['cells']} it_wall_s={it['wall_s']:.2f} "
                f"it_peak_MB={it['peak_MB']:.0f} it_newton={it['iterations']} "
                f"it_krylov={it['krylov']}")
        if not args.no_direct:
            d = kept[args.direct]
            diffs = {f: field_difference(d["fields"][f], it["fields"][f]) for f in d["fields"]}
            line += (f" direct_wall_s={d['wall_s']:.2f} direct_peak_MB={d['peak_MB']:.0f} "
                     f"wall_ratio={it['wall_s'] / d['wall_s']:.3f} "
                     f"mem_ratio={it['peak_MB'] / d['peak_MB']:.3f} "
                     + " ".join(f"diff_{f}={v:.2e}" for f, v in diffs.items()))
        print(line, flush=True)


if __name__ == "__main__":
    main()
