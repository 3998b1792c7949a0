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

from benchmark_steady import best, field_difference, in_fresh_process, solve_record


def _case(scene_name: str, n: int, linear_solver: str) -> dict:
    """Solve one case in this (fresh) process and return its measurements."""
    import fipymodel as fm
    return solve_record(fm, fm.scene(scene_name, n=n, linear_solver=linear_solver))


def run_case(*args) -> dict:
    """Run :func:`_case` in a fresh spawned process."""
    return in_fresh_process(_case, *args)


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
