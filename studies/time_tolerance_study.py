"""Work and precision of ``time_tolerance`` on the start-up transient.

    python studies/time_tolerance_study.py                 # paper-startup n = 50
    python studies/time_tolerance_study.py --quick         # n = 20 (a check)

``paper-startup`` (from the empty crusher, snapshots 0.00105, 0.0525, 0.105,
105, 120) is marched with the default step control (dt doubling from 0.001
while the Newton solves are easy) and with time_tolerance 1e-1, 1e-2, 1e-3
(dt from the local-error estimate, ``solvers/timestep.py``), each from the
scene's first step dt = 0.001, and once more at 1e-3 from dt = 1e-5 (the
first step has no estimate: it keeps its dt's error).  Each run's
error at a snapshot is the largest over vx, vy, p, J of max|f - f_ref| /
max|f_ref|.  The reference of the three early snapshots is Richardson's
2 x(dt/2) - x(dt) from fixed steps dt = 2.1e-4 and 1.05e-4 (its correction,
|x_ref - x(dt/2)|, is printed); that of t = 105 and 120 is the steady state
(the late snapshots' time error is the distance from it).

Prints the table and a ``RESULT`` line per case; writes
``studies/output/time_tolerance/time_tolerance_n<n>.png`` (error at the
three early snapshots against steps and wall time) and ``table_n<n>.csv``.
"""

from __future__ import annotations

import argparse
import pathlib
import time

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import fipymodel as fm  # noqa: E402
from fipymodel.solvers import transient  # noqa: E402
from fipymodel.runner import solve_steady  # noqa: E402

OUT = pathlib.Path(__file__).parent / "output" / "time_tolerance"
FIELDS = ("vx", "vy", "p", "J")
EARLY = 3                                   # the snapshots with a fixed-step reference
KW = dict(dt_max=10.0, tolerance=1e-8, initial="empty")


def error(state, ref) -> float:
    """max over FIELDS of max|f - f_ref| / max|f_ref|."""
    return max(float(np.abs(state[k] - ref[k]).max() / np.abs(ref[k]).max()) for k in FIELDS)


def richardson_reference(model, times: list[float], dt: float) -> tuple[list[dict], list[float]]:
    """2 x(dt/2) - x(dt) at ``times`` from fixed steps dt and dt/2, and its
    corrections max|x_ref - x(dt/2)| / max|x_ref| (:func:`error`)."""
    coarse, _ = transient.march(model, times=times, dt=dt, adaptive_dt=False,
                                time_tolerance=None, **KW)
    fine, _ = transient.march(model, times=times, dt=dt / 2, adaptive_dt=False,
                              time_tolerance=None, **KW)
    refs = [{k: 2 * f[k] - c[k] for k in FIELDS} for c, f in zip(coarse, fine)]
    return refs, [error(f, r) for f, r in zip(fine, refs)]


def reference(model, times: list[float], dt: float) -> tuple[list[dict], list[float], float]:
    """Richardson from fixed steps dt and dt/2 at the early ``times``, the steady
    state at the later ones; the Richardson corrections and the wall time."""
    t0 = time.perf_counter()
    refs, corrections = richardson_reference(model, times[:EARLY], dt)
    steady, _ = solve_steady(fm.Model(fm.scene("paper", n=model.scene.n)))
    refs += [{k: steady[k] for k in FIELDS}] * (len(times) - EARLY)
    return refs, corrections, time.perf_counter() - t0


#: (time_tolerance, first dt): None is the default step control
CASES = ((None, 1e-3), (1e-1, 1e-3), (1e-2, 1e-3), (1e-3, 1e-3), (1e-3, 1e-5))


def case(model, times, tol, dt) -> dict:
    """One march (``tol`` None: the default step control): errors and work."""
    t0 = time.perf_counter()
    states, report = transient.march(model, times=times, dt=dt, adaptive_dt=True,
                                     time_tolerance=tol, **KW)
    wall = time.perf_counter() - t0
    return dict(tol=tol, dt=dt, states=states, steps=report.steps, rejected=report.rejected_steps,
                newton=report.snapshots[-1].newton_iterations, wall=wall,
                estimate=[r.time_error_estimate for r in report.snapshots])


def plot(cases, times, path: pathlib.Path) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.4), sharey=True)
    series = [c for c in cases if c["tol"] is not None and c["dt"] == 1e-3]
    default = [c for c in cases if c["tol"] is None]
    small = [c for c in cases if c["tol"] is not None and c["dt"] != 1e-3]
    for k, marker in ((0, "^"), (1, "o"), (2, "s")):
        for ax, work in zip(axes, ("steps", "wall")):
            line, = ax.loglog([c[work] for c in series], [c["errors"][k] for c in series],
                              marker + "-", label=f"time_tolerance, t = {times[k]:g}")
            for group, style in ((default, dict(mfc="none", ms=9)), (small, dict(mfc="k"))):
                ax.loglog([c[work] for c in group], [c["errors"][k] for c in group], marker,
                          color=line.get_color(), **style)
            for c in series + small:
                ax.annotate(f"{c['tol']:g}" + (f", dt {c['dt']:g}" if c in small else ""),
                            (c[work], c["errors"][k]), textcoords="offset points",
                            xytext=(4, 4), fontsize=6)
    for ax in axes:
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    axes[0].set(xlabel="time steps", ylabel="largest relative field error")
    axes[1].set(xlabel="wall time of the march (s)")
    axes[0].legend(fontsize=7)
    fig.suptitle(f"paper-startup n = {cases[0]['n']}: error at the early snapshots (open: "
                 "default dt control; filled: first dt 1e-5)", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=50)
    ap.add_argument("--quick", action="store_true", help="n = 20")
    ap.add_argument("--out", type=pathlib.Path, default=OUT)
    args = ap.parse_args(argv)
    n = 20 if args.quick else args.n
    scene = fm.scene("paper-startup", n=n)
    model = fm.Model(scene)
    times = list(scene.snapshots)
    refs, corrections, ref_wall = reference(model, times, 2.1e-4)
    print(f"reference ({ref_wall:.0f} s): Richardson correction at "
          + ", ".join(f"t = {t:g}: {c:.1e}" for t, c in zip(times, corrections)), flush=True)
    cases = []
    for tol, dt in CASES:
        c = case(model, times, tol, dt)
        c["n"], c["errors"] = n, [error(s, r) for s, r in zip(c["states"], refs)]
        cases.append(c)
        print(f"time_tolerance={tol} dt={dt:g}: {c['steps']} steps, {c['wall']:.1f} s", flush=True)
    head = ("time_tolerance", "first dt", "steps", "rejected", "Newton", "wall s",
            *(f"err t={t:g}" for t in times), "largest estimate")
    rows = [(("default" if c["tol"] is None else f"{c['tol']:g}"), f"{c['dt']:g}", str(c["steps"]),
             str(c["rejected"]), str(c["newton"]), f"{c['wall']:.1f}",
             *(f"{e:.2e}" for e in c["errors"]),
             "-" if c["tol"] is None else f"{np.nanmax(c['estimate']):.2e}") for c in cases]
    print(f"\npaper-startup n = {n}")
    print(" | ".join(head))
    for row in rows:
        print(" | ".join(row))
    for c, row in zip(cases, rows):
        print(f"RESULT time_tolerance={row[0]} dt={row[1]} n={n} steps={c['steps']} "
              f"rejected={c['rejected']} "
              f"newton={c['newton']} wall_s={c['wall']:.2f} "
              + " ".join(f"err_t{t:g}={e:.3e}" for t, e in zip(times, c["errors"])))
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"table_n{n}.csv").write_text(
        "\n".join(",".join(r) for r in [head, *rows]) + "\n")
    plot(cases, times, args.out / f"time_tolerance_n{n}.png")


if __name__ == "__main__":
    main()
