"""Benchmark: FiPy's re-discretisation of a term against its term map (fv/term_maps.py).

Run on demand (not in the test suite), from anywhere inside the repository:

    python studies/benchmark_assembly.py               # terms n = 50, 100, 200; two solves
    python studies/benchmark_assembly.py --n 50 --no-solves             # the terms only
    python studies/benchmark_assembly.py --baseline REV --repeat 3 --t-end 0.5 --simplec-n 50

Part 1, the terms (this checkout only, one process): on the ``paper`` grid
at each ``--n``, per term kind (``DiffusionTerm``, ``UpwindConvectionTerm``
and the momentum rows ``UpwindConvectionTerm(F) - DiffusionTerm(eta)`` of vx:
walls fixed, open faces zero-gradient), the time of one assembly the old way
(``term_matrix`` of a fresh FiPy term, as the code did at every Newton
iteration and time step) and the new way (the map's sparse product), each at
new random coefficients, alternately, the least over ``--repeat`` rounds of
``--calls`` calls; printed with their ratio old/new, the map's one-off build
time and the number of assemblies after which the map has paid for itself.

Part 2, whole solves: the steady ``paper`` scene at ``--steady-n`` and the
start-up transient ``paper-startup`` at ``--transient-n`` to ``--t-end``
(and with ``--simplec-n N`` the ``paper`` scene by plain SIMPLEC sweeps).
The baseline revision (default: the parent of the commit that added
``fipymodel/fv/term_maps.py``) is exported with ``git archive REV | tar -x``
into a temporary directory; each solve runs in its own subprocess with
``PYTHONPATH`` set to that directory (old) or to this checkout's work tree
(new), alternately, ``--repeat`` times, the least wall time kept.  Printed:
wall time old/new and their ratio, the assembly time the solver reports
(steady only), Newton iterations or SIMPLEC sweeps (and time steps) old/new,
and the largest field difference max|new - old| / max|old| over vx, vy, p, J.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FIELDS = ("vx", "vy", "p", "J")


# -- part 1: the terms -----------------------------------------------------------------
def time_terms(n: int, calls: int, repeat: int) -> list[dict]:
    import fipy
    import fipymodel as fm
    from fipymodel.fv.operators import term_matrix
    from fipymodel.fv.term_maps import DiffusionMap, UpwindConvectionMap, assemble

    model = fm.Model(fm.scene("paper", n=n))
    disc = model.disc
    ops, mesh, var = disc.ops, disc.mesh, disc.vx
    rng = np.random.default_rng(n)
    eta_var = fipy.FaceVariable(mesh=mesh)
    velocity = fipy.FaceVariable(mesh=mesh, rank=1)

    def coefficients():
        F = rng.normal(size=ops.nf)
        return rng.uniform(0.01, 1.0, ops.nf), np.where(rng.random(ops.nf) < 0.1, 0.0, F)

    def old_diffusion(eta, F):
        eta_var.setValue(eta)
        return term_matrix(fipy.DiffusionTerm(coeff=eta_var), var)

    def old_convection(eta, F):
        velocity.setValue(ops.normals * (F / ops.areas))
        return term_matrix(fipy.UpwindConvectionTerm(coeff=velocity), var)

    def old_momentum(eta, F):
        eta_var.setValue(eta)
        velocity.setValue(ops.normals * (F / ops.areas))
        return term_matrix(fipy.UpwindConvectionTerm(coeff=velocity)
                           - fipy.DiffusionTerm(coeff=eta_var), var)

    t0 = time.perf_counter()
    diffusion = DiffusionMap(var)
    t_diffusion = time.perf_counter() - t0
    t0 = time.perf_counter()
    convection = UpwindConvectionMap(var)
    t_convection = time.perf_counter() - t0
    kinds = [
        ("DiffusionTerm", old_diffusion, lambda eta, F: diffusion.system(eta), t_diffusion),
        ("UpwindConvectionTerm", old_convection, lambda eta, F: convection.system(F),
         t_convection),
        ("momentum: convection - diffusion", old_momentum,
         lambda eta, F: assemble((convection, F), (diffusion, -eta)), t_diffusion + t_convection),
    ]
    rows = []
    for name, old, new, build in kinds:
        best = {"old": np.inf, "new": np.inf}
        for _ in range(repeat):
            for label, f in (("old", old), ("new", new)):
                args = [coefficients() for _ in range(calls)]
                t0 = time.perf_counter()
                for eta, F in args:
                    f(eta, F)
                best[label] = min(best[label], (time.perf_counter() - t0) / calls)
        # the two agree (the tests hold them to 1e-12)
        eta, F = coefficients()
        A_old, b_old = old(eta, F)
        A_new, b_new = new(eta, F)
        err = abs(A_new - A_old).max() / abs(A_old).max()
        rows.append({"n": n, "cells": ops.nc, "term": name, "old_s": best["old"],
                     "new_s": best["new"], "build_s": build, "difference": float(err),
                     "colours": diffusion.ncolours})
    return rows


def print_terms(rows: list[dict]) -> None:
    print("\n## One assembly: term_matrix of a fresh FiPy term (old) against the map (new)\n")
    print("| n | cells | term | old | new | old / new | map build | pays off after |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        gain = r["old_s"] - r["new_s"]
        after = f"{r['build_s'] / gain:.1f} assemblies" if gain > 0 else "never"
        print(f"| {r['n']} | {r['cells']:,} | {r['term']} | {1e3 * r['old_s']:.2f} ms | "
              f"{1e3 * r['new_s']:.3f} ms | {r['old_s'] / r['new_s']:.0f}x | "
              f"{1e3 * r['build_s']:.0f} ms | {after} |")
    for r in rows:
        print(f"RESULT term n={r['n']} {r['term']!r}: ratio {r['old_s'] / r['new_s']:.1f}, "
              f"difference {r['difference']:.1e}, colours {r['colours']}")


# -- part 2: whole solves ----------------------------------------------------------------
SOLVE = r"""
import json, sys, time
import numpy as np
import fipymodel as fm
spec, out, root = json.loads(sys.argv[1]), sys.argv[2], sys.argv[3]
assert fm.__file__.startswith(root), (fm.__file__, root)
name = spec.pop("name")
t0 = time.perf_counter()
ds = fm.solve(fm.scene(name, **spec))
wall = time.perf_counter() - t0
a = ds.attrs
np.savez(out, **{f: ds[f].values for f in ("vx", "vy", "p", "J") if f in ds})
print(json.dumps({"wall_s": wall, "iterations": int(a["iterations"]),
                  "steps": int(a.get("steps", 0)), "reason": str(a["reason"]),
                  "assembly_s": float(a.get("time_assembly_s", float("nan"))),
                  "J_s": float(a.get("time_microinertia_s", 0.0))}))
"""


def solve_in_subprocess(root: Path, spec: dict, out: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(root)}
    done = subprocess.run([sys.executable, "-c", SOLVE, json.dumps(spec), str(out), str(root)],
                          env=env, capture_output=True, text=True, cwd=tempfile.gettempdir())
    if done.returncode:
        raise RuntimeError(f"solve {spec} under {root} failed:\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def default_baseline() -> str:
    added = subprocess.run(["git", "-C", str(ROOT), "log", "--diff-filter=A", "--format=%H", "--",
                            "fipymodel/fv/term_maps.py"], capture_output=True, text=True,
                           check=True).stdout.split()
    return f"{added[-1]}^" if added else "HEAD"


def export(rev: str, into: Path) -> str:
    sha = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", rev], capture_output=True,
                         text=True, check=True).stdout.strip()
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev], capture_output=True,
                             check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    return sha


def time_solves(cases, baseline: str, repeat: int) -> list[dict]:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        old_root = Path(tmp) / "old"
        old_root.mkdir()
        sha = export(baseline, old_root)
        print(f"\nbaseline: {baseline} = {sha}, exported to {old_root}; new: work tree {ROOT}")
        for label, spec in cases:
            runs = {"old": [], "new": []}
            for k in range(repeat):
                for side, root in (("old", old_root), ("new", ROOT)):
                    out = Path(tmp) / f"{side}.npz"
                    runs[side].append(solve_in_subprocess(root, dict(spec), out))
                    print(f"  {label} {side} run {k + 1}: {runs[side][-1]['wall_s']:.2f} s",
                          flush=True)
            fields = {side: dict(np.load(Path(tmp) / f"{side}.npz")) for side in runs}
            diff = 0.0
            for f in FIELDS:
                if f in fields["old"]:
                    o, n_ = fields["old"][f], fields["new"][f]
                    diff = max(diff, float(np.nanmax(np.abs(n_ - o)) / np.nanmax(np.abs(o))))
            best = {side: min(r, key=lambda x: x["wall_s"]) for side, r in runs.items()}
            rows.append({"case": label, "old": best["old"], "new": best["new"], "difference": diff,
                         "baseline": sha})
    return rows


def seconds(t: float) -> str:
    return "-" if not np.isfinite(t) else f"{t:.2f} s"


def print_solves(rows: list[dict]) -> None:
    print("\n## Whole solves, baseline (old) against this checkout (new), subprocesses\n")
    print("| case | wall old | wall new | old / new | assembly old / new | "
          "iterations (Newton or sweeps) old / new | steps | field difference |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        o, n = r["old"], r["new"]
        steps = f"{o['steps']} / {n['steps']}" if o["steps"] else "-"
        print(f"| {r['case']} | {o['wall_s']:.2f} s | {n['wall_s']:.2f} s | "
              f"{o['wall_s'] / n['wall_s']:.2f}x | "
              f"{seconds(o['assembly_s'])} / {seconds(n['assembly_s'])} | "
              f"{o['iterations']} / {n['iterations']} | {steps} | {r['difference']:.1e} |")
    for r in rows:
        o, n = r["old"], r["new"]
        print(f"RESULT solve {r['case']}: old {o['wall_s']:.2f} s, new {n['wall_s']:.2f} s, "
              f"ratio {o['wall_s'] / n['wall_s']:.2f}, iterations "
              f"{r['old']['iterations']}/{r['new']['iterations']}, baseline {r['baseline']}")


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, nargs="*", default=[50, 100, 200], help="grids of part 1")
    p.add_argument("--calls", type=int, default=5, help="assemblies per timing (part 1)")
    p.add_argument("--repeat", type=int, default=2, help="rounds; the least time is kept")
    p.add_argument("--no-solves", action="store_true", help="part 1 only")
    p.add_argument("--steady-n", type=int, default=100)
    p.add_argument("--transient-n", type=int, default=50)
    p.add_argument("--t-end", type=float, default=2.0, help="end time of paper-startup")
    p.add_argument("--simplec-n", type=int, default=0,
                   help="also the paper scene by plain SIMPLEC at this n (0: not)")
    p.add_argument("--baseline", default=None,
                   help="old revision (default: the parent of the commit adding term_maps.py)")
    args = p.parse_args(argv)
    rows = []
    for n in args.n:
        rows += time_terms(n, args.calls, args.repeat)
    if rows:
        print_terms(rows)
    if args.no_solves:
        return
    cases = [(f"paper n = {args.steady_n} (steady)", dict(name="paper", n=args.steady_n)),
             (f"paper-startup n = {args.transient_n}, t_end = {args.t_end:g}",
              dict(name="paper-startup", n=args.transient_n, t_end=args.t_end,
                   snapshots=[args.t_end]))]
    if args.simplec_n:
        cases.append((f"paper n = {args.simplec_n}, SIMPLEC",
                      dict(name="paper", n=args.simplec_n, solver="simplec",
                           max_iterations=100000)))
    print_solves(time_solves(cases, args.baseline or default_baseline(), args.repeat))


if __name__ == "__main__":
    main()
