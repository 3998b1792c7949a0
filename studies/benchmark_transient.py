"""Benchmark of the paper's start-up transient against the steady solve, old code and new, in one run.

Run on demand (not in the test suite), from anywhere inside the repository:

    python studies/benchmark_transient.py                      # n = 200, old = 4a4ce37
    python studies/benchmark_transient.py --n 100 --baseline 4a4ce37 --repeat 2

Issue 16 asks ``paper-startup`` (t = 0 ... 120, snapshots at the paper's
times) at n = 200 within 4x of the steady ``paper`` solve of the same run and
install, and levers that keep the step sequence to leave the snapshots
unchanged to 1e-6 (relative, each field) against the present code.  Every
solve runs in a fresh spawned process (ru_maxrss is its own), alternately old
(the baseline revision's package, extracted by ``git archive``) and new (this
checkout), ``--repeat`` times; the least wall time is kept.

Printed per version: the steady and transient wall times and their ratio,
steps, Newton iterations, factorisations, GMRES iterations and peak memory; then the new/old
speed-ups and, per snapshot, the largest relative field difference
max|new - old| / max|old| over vx, vy, p, J; and ``RESULT`` lines for grep.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import resource
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from benchmark_steady import FIELDS, extract_baseline, field_difference, git

DEFAULT_BASELINE = "4a4ce37"     # the code before issue 16


def _solve(kind: str, n: int, linear: str, code_root: str, baseline: bool) -> dict:
    """One steady ``paper`` or transient ``paper-startup`` solve in this (fresh) process."""
    if baseline:
        sys.path.insert(0, code_root)
    import fipymodel as fm
    assert Path(fm.__file__).resolve().is_relative_to(Path(code_root).resolve())
    scene = fm.scene("paper-startup" if kind == "transient" else "paper", n=n,
                     linear_solver=linear)
    t0 = time.perf_counter()
    ds = fm.solve(scene)
    wall = time.perf_counter() - t0
    a = ds.attrs
    out = {"wall_s": wall, "peak_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
           "cells": int(a["number_of_cells"]), "reason": str(a["reason"]),
           "factorizations": int(a.get("linear_factorizations", -1)),
           "gmres": int(a.get("linear_krylov_iterations", -1))}
    if kind == "transient":
        out.update(steps=int(a["steps"]), iterations=int(ds["newton_iterations"].values[-1]),
                   times=[float(t) for t in ds["time"].values],
                   fields=[{f: ds[f].isel(time=k).values for f in FIELDS}
                           for k in range(ds.sizes["time"])])
    else:
        out.update(iterations=int(a["iterations"]), fields=[{f: ds[f].values for f in FIELDS}])
    return out


def run(*args) -> dict:
    """:func:`_solve` in a fresh spawned process."""
    with ProcessPoolExecutor(max_workers=1, mp_context=mp.get_context("spawn")) as pool:
        return pool.submit(_solve, *args).result()


def _least(runs: list[dict]) -> dict:
    return {**runs[0], "wall_s": min(r["wall_s"] for r in runs),
            "peak_MB": min(r["peak_MB"] for r in runs)}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--baseline", default=DEFAULT_BASELINE, metavar="REV",
                    help="git revision of the old code (default: %(default)s)")
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--repeat", type=int, default=1, metavar="K")
    ap.add_argument("--linear", default="auto", help="linear_solver of the scenes")
    ap.add_argument("--new-only", action="store_true", help="skip the old code")
    args = ap.parse_args(argv)
    root = Path(git(Path(__file__).resolve().parent, "rev-parse", "--show-toplevel"))
    head = git(root, "rev-parse", "--short", "HEAD")
    dirty = " + uncommitted changes" if git(root, "status", "--porcelain", "fipymodel") else ""
    print(f"old: {args.baseline}   new: {head}{dirty}   n = {args.n}, linear {args.linear}, "
          f"repeat {args.repeat}")
    versions = [False] if args.new_only else [True, False]
    results = {}
    with tempfile.TemporaryDirectory(prefix="fipymodel-baseline-") as tmp:
        if not args.new_only:
            extract_baseline(root, args.baseline, tmp)
        for kind in ("steady", "transient"):
            runs = {v: [] for v in versions}
            for _ in range(args.repeat):
                for old in versions:
                    runs[old].append(run(kind, args.n, args.linear,
                                         tmp if old else str(root), old))
            for old in versions:
                results[(old, kind)] = _least(runs[old])
    print(f"{'code':<5}{'steady s':>10}{'transient s':>13}{'ratio':>8}{'steps':>7}{'its':>6}"
          f"{'factor.':>9}{'GMRES':>7}{'steady MB':>11}{'trans. MB':>11}  reason")
    for old in versions:
        s, t = results[(old, "steady")], results[(old, "transient")]
        name = "old" if old else "new"
        ratio = t["wall_s"] / s["wall_s"]
        print(f"{name:<5}{s['wall_s']:>10.1f}{t['wall_s']:>13.1f}{ratio:>7.1f}x{t['steps']:>7}"
              f"{t['iterations']:>6}{t['factorizations']:>9}{t['gmres']:>7}{s['peak_MB']:>11.0f}"
              f"{t['peak_MB']:>11.0f}  {s['reason']}/{t['reason']}")
        print(f"RESULT code={name} n={args.n} steady_s={s['wall_s']:.2f} "
              f"transient_s={t['wall_s']:.2f} ratio={ratio:.2f} steps={t['steps']} "
              f"iterations={t['iterations']} factorizations={t['factorizations']} "
              f"gmres={t['gmres']}")
    if args.new_only:
        return
    for kind in ("steady", "transient"):
        old, new = results[(True, kind)], results[(False, kind)]
        print(f"{kind}: new/old time {new['wall_s'] / old['wall_s']:.2f} "
              f"(speed-up {old['wall_s'] / new['wall_s']:.2f}x)")
        times = old.get("times", [None])
        for k, (a, b) in enumerate(zip(old["fields"], new["fields"])):
            diffs = {f: field_difference(a[f], b[f]) for f in FIELDS}
            where = f"t = {times[k]:g}" if times[k] is not None else "steady"
            print(f"  {where:<12} max rel diff " + "  ".join(f"{f} {d:.1e}" for f, d in diffs.items())
                  + ("  (within 1e-6)" if max(diffs.values()) <= 1e-6 else "  (ABOVE 1e-6)"))


if __name__ == "__main__":
    main()
