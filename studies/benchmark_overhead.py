"""Benchmark of what ``fipymodel run`` spends beyond the solve, old code against new.

Run on demand (not in the test suite), from anywhere inside the repository:

    python studies/benchmark_overhead.py                       # paper n = 200, 3 repeats
    python studies/benchmark_overhead.py --n 50 --repeat 5 --baseline HEAD~3

Each run is the command ``fipymodel run paper --n N --out FILE.nc`` in a fresh
Python process (its progress lines go to a pipe, as in a log), alternately the
baseline revision (``git archive REV fipymodel`` extracted into a temporary
directory and imported from there) and the code of this checkout, ``--repeat
K`` times each; every time printed is the minimum over the repeats, each part
on its own.  The process runs ``fipymodel.cli.main`` with a few functions
wrapped by timers (the names both versions share; a part a version lacks
prints ``-``):

  command   the whole command, from starting the process to its exit (timed outside)
  solve     the solve's own ``wall_time_s`` (the result's attribute)
  overhead  command - solve: what the user waits for beyond the solve, made of
    startup   the interpreter until this script runs (``/proc``: the process's age)
    import    ``import fipymodel.cli`` (the package and what it imports)
    cli       the command outside ``fm.solve`` and the summary: arguments, scene, checks
    model     ``Model(scene)``: grid, discretisation, balances
    unsolved  ``solve_steady`` outside its own ``wall_time_s``
    dataset   ``state_dataset`` without the derived quantities
    derived   the headline numbers, the face variables and the diagnostics
    file      writing the netCDF file (atomically)
    summary   the printed summary
    exit      from the command's return to the process's end
    other     the rest (overhead - the parts)

and the ratio new/old of the overhead.  Times are wall-clock on a machine that
may be shared: compare the two versions within one run.  The script asserts
nothing; the test suite runs it once on a small grid to check that it prints
its table.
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

#: the parts of the overhead, in the order printed
PARTS = ("startup", "import", "cli", "model", "unsolved", "dataset", "derived", "file",
         "summary", "exit", "other")
#: what a child process prints before its JSON record
MARK = "BENCHMARK-OVERHEAD "


def _process_age() -> float:
    """Seconds since this process started, from /proc (nan where there is none)."""
    try:
        ticks = int(Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()[19])
        return time.clock_gettime(time.CLOCK_BOOTTIME) - ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, AttributeError):
        return float("nan")


def _child(code_root: str, baseline: bool, n: int, out: str) -> None:
    """In a fresh process: ``fipymodel run paper --n n --out out`` with timers, then
    print one JSON record (seconds per part, relative to the process's start)."""
    begun = time.perf_counter()
    startup = _process_age()
    if baseline:
        sys.path.insert(0, code_root)
    import fipymodel.cli as cli
    imported = time.perf_counter()
    import fipymodel as fm
    assert Path(fm.__file__).resolve().is_relative_to(Path(code_root).resolve()), \
        f"fipymodel imported from {fm.__file__}, expected under {code_root}"
    import importlib
    spent = {part: 0.0 for part in PARTS}
    spent["startup"], spent["import"] = startup, imported - begun
    marks = {}
    found = set()

    def timed(module_name: str, owner_name: str | None, name: str, part: str,
              less: tuple = ()) -> None:
        """Wrap ``module.[owner.]name`` so that its time adds to ``part`` (minus the
        parts in ``less`` measured inside it)."""
        try:
            module = importlib.import_module(module_name)
            owner = getattr(module, owner_name) if owner_name else module
            function = getattr(owner, name)
        except (ImportError, AttributeError):
            return
        found.add(part)

        def wrapper(*args, **kwargs):
            inner = {p: spent[p] for p in less}
            marks.setdefault(f"{part}_first", time.perf_counter())
            t0 = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                spent[part] += (time.perf_counter() - t0
                                - sum(spent[p] - inner[p] for p in less))

        setattr(owner, name, wrapper)

    captured = {}

    def install_timers() -> None:
        timed("fipymodel.runner", None, "Model", "model")
        timed("fipymodel.runner", None, "solve_steady", "unsolved")
        for name in ("boundary_variables", "headline_numbers", "diagnostics"):
            timed("fipymodel.output.dataset", None, name, "derived")
        timed("fipymodel.runner", None, "state_dataset", "dataset", less=("derived",))
        timed("fipymodel.output.checkpoint", "ResultFile", "write", "file")
        timed("fipymodel.cli", None, "summary", "summary")
        timed("fipymodel.runner", None, "solve", "solve_call")
        runner = sys.modules["fipymodel.runner"]
        state_dataset = runner.state_dataset

        def keeping(*args, **kwargs):
            ds = state_dataset(*args, **kwargs)
            captured["wall_time_s"] = float(ds.attrs["wall_time_s"])
            return ds

        runner.state_dataset = keeping

    command = cli.COMMANDS["run"]

    def run_with_timers(args):
        """The run command, its functions wrapped first: once ``main`` has set up the
        process as for any run (the modules the timers wrap are imported here, if not
        already: their time counts as import)."""
        t0 = time.perf_counter()
        install_timers()
        spent["import"] += time.perf_counter() - t0
        spent["installing"] = time.perf_counter() - t0
        return command(args)

    cli.COMMANDS["run"] = run_with_timers
    spent["solve_call"] = 0.0
    sys.argv = ["fipymodel", "run", "paper", "--n", str(n), "--out", out]
    started = time.perf_counter()
    code = cli.main()                 # as the console script ``fipymodel`` calls it
    ended = time.perf_counter()
    solve = captured["wall_time_s"]
    spent["unsolved"] -= solve
    spent["cli"] = ((ended - started) - spent["solve_call"] - spent["summary"]
                    - spent["installing"])
    spent["cli_before"] = marks.get("solve_call_first", started) - started
    missing = [p for p in ("model", "unsolved", "dataset", "derived", "file", "summary")
               if p not in found]
    record = {"code": code, "solve": solve, "missing": missing, "age_at_end": _process_age(),
              "in_process": ended - begun, **spent}
    print(MARK + json.dumps(record), flush=True)
    sys.exit(code)


def run_once(code_root: str, baseline: bool, n: int, folder: str) -> dict:
    """One timed command in a fresh process: its record with ``command`` (seconds from
    starting the process to its exit) and the parts the process measured."""
    out = os.path.join(folder, f"{'old' if baseline else 'new'}_n{n}.nc")
    if os.path.exists(out):
        os.unlink(out)
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, __file__, "--child", code_root,
                        "--child-baseline", str(int(baseline)), "--n", str(n), "--out", out],
                       capture_output=True, text=True, cwd=folder)
    command = time.perf_counter() - t0
    if r.returncode != 0:
        raise RuntimeError(f"the {'baseline' if baseline else 'new'} run failed "
                           f"(exit {r.returncode}):\n{r.stderr[-3000:]}")
    line = next(line for line in r.stdout.splitlines() if line.startswith(MARK))
    record = json.loads(line[len(MARK):])
    record["command"] = command
    record["summary_text"] = [line for line in r.stdout.splitlines()
                              if not line.startswith(MARK)]
    # the parts measured inside sum to the time inside; startup and exit frame them
    inside = record["in_process"]
    record["exit"] = max(command - record["startup"] - inside, 0.0)
    record["overhead"] = command - record["solve"]
    record["other"] = record["overhead"] - sum(record[p] for p in PARTS if p != "other")
    return record


def best(runs: list[dict]) -> dict:
    """Per number, the minimum over ``runs`` (each part its own minimum); ``other``
    and ``overhead`` as the minima of their own."""
    keys = ("command", "solve", "overhead", *PARTS)
    return {k: min(r[k] for r in runs) for k in keys} | {"missing": runs[0]["missing"]}


def git(root: Path, *args: str) -> str:
    """Output of ``git -C root args``."""
    return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True,
                          check=True).stdout.strip()


def extract_baseline(root: Path, rev: str, into: str) -> None:
    """Extract (and byte-compile, as an installed package is) the ``fipymodel``
    package of revision ``rev`` into ``into``."""
    import compileall
    archive = subprocess.run(["git", "-C", str(root), "archive", rev, "fipymodel"],
                             capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", into], input=archive, check=True)
    compileall.compile_dir(into, quiet=1)


def table(n: int, old: dict, new: dict, repeat: int) -> None:
    """Print the table of one grid: a row per number, old and new, the ratio new/old."""
    print(f"fipymodel run paper --n {n}: seconds, minimum of {repeat} run(s) per version")
    print(f"{'':<10}{'old s':>9}{'new s':>9}{'new/old':>9}")

    def row(key: str, indent: str = "") -> None:
        o, w = old[key], new[key]
        shown_o = "-" if key in old["missing"] else f"{o:.3f}"
        shown_w = "-" if key in new["missing"] else f"{w:.3f}"
        ratio = f"{w / o:.3f}" if o > 0 and key not in old["missing"] + new["missing"] else "-"
        print(f"{indent + key:<10}{shown_o:>9}{shown_w:>9}{ratio:>9}", flush=True)

    row("command")
    row("solve")
    row("overhead")
    for part in PARTS:
        row(part, "  ")
    ratio = new["overhead"] / old["overhead"]
    print(f"RESULT n={n} old_command_s={old['command']:.3f} new_command_s={new['command']:.3f} "
          f"old_solve_s={old['solve']:.3f} new_solve_s={new['solve']:.3f} "
          f"old_overhead_s={old['overhead']:.3f} new_overhead_s={new['overhead']:.3f} "
          f"overhead_ratio={ratio:.3f}", flush=True)


def default_baseline(root: Path) -> str:
    """The revision before the one that added this benchmark (the code it was written
    to compare against)."""
    added = git(root, "log", "--diff-filter=A", "--format=%H", "--",
                "studies/benchmark_overhead.py").splitlines()
    return f"{added[-1]}^" if added else "HEAD"


def main(argv: list[str] | None = None) -> None:
    """Run the old/new comparison given on the command line (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--baseline", metavar="REV",
                    help="git revision of the old code (default: the parent of the commit "
                         "that added this script)")
    ap.add_argument("--n", type=int, default=200, help="grid size (default: %(default)s)")
    ap.add_argument("--repeat", type=int, default=3, metavar="K",
                    help="runs per version, alternating old/new; minimum kept (default: "
                         "%(default)s)")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--child-baseline", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        _child(args.child, bool(args.child_baseline), args.n, args.out)
        return
    root = Path(git(Path(__file__).resolve().parent, "rev-parse", "--show-toplevel"))
    args.baseline = args.baseline or default_baseline(root)
    rev = git(root, "rev-parse", "--short", args.baseline)
    dirty = " + uncommitted changes" if git(root, "status", "--porcelain", "fipymodel") else ""
    print(f"old: {args.baseline} ({rev})   new: {root} at "
          f"{git(root, 'rev-parse', '--short', 'HEAD')}{dirty}   n {args.n}, "
          f"repeat {args.repeat}", flush=True)
    with tempfile.TemporaryDirectory(prefix="fipymodel-overhead-") as tmp:
        code = os.path.join(tmp, "baseline")
        os.mkdir(code)
        extract_baseline(root, args.baseline, code)
        runs: dict[bool, list[dict]] = {True: [], False: []}
        for _ in range(args.repeat):
            for baseline in (True, False):
                runs[baseline].append(run_once(code if baseline else str(root), baseline,
                                               args.n, tmp))
    table(args.n, best(runs[True]), best(runs[False]), args.repeat)


if __name__ == "__main__":
    main()
