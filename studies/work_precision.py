"""Error against run time (work-precision) for the verification problems.

    python studies/work_precision.py            # grids 25 ... 200
    python studies/work_precision.py --quick    # grids 25, 50 (a test runs this)

Problems, each on grid levels n and on the solver paths that make sense:

* ``poiseuille``: straight channel, relative L2 error of vy against
  Hagen-Poiseuille (coupled; SIMPLEC up to n = 100);
* ``characteristic``: one-way-coupled channel, relative L1 error of J against
  the characteristic solution, upwind vs TVD;
* ``manufactured``: the variable-viscosity manufactured solution on the
  funnel mask (fipymodel.verification.manufactured), Stokes and with inertia (coupled),
  Stokes with SIMPLEC up to n = 50;
* ``paper``: the paper scene against Richardson extrapolation of its three
  finest grids: the observed order p of the outflow rate and max pressure and
  the estimated error of each grid (coupled; SIMPLEC at n = 25, 50 against
  the same reference: 27 s at n = 50, hours at the paper's grid).

Writes ``studies/output/work_precision.nc`` (dims: problem/config x n) and a
log-log plot ``work_precision.png``; prints the table.
"""

from __future__ import annotations

import argparse
import pathlib
import time

import numpy as np
import xarray as xr

import fipymodel as fm
from fipymodel.verification.exact import characteristic_J, poiseuille_vy
from fipymodel.verification.manufactured import manufactured_errors

OUT = pathlib.Path(__file__).parent / "output"


def timed(scene):
    t0 = time.perf_counter()
    model = fm.Model(scene)
    state, info = fm.solve_steady(model)
    return model, state, time.perf_counter() - t0


def poiseuille(n, solver):
    sc = fm.scene("channel", n=n, p0=0.5, solver=solver, max_iterations=100000)
    model, state, wall = timed(sc)
    x = np.asarray(model.grid.mesh.cellCenters[0])
    exact = poiseuille_vy(x, p0=sc.p0, g=sc.g, eta=sc.eta0)
    return np.linalg.norm(state["vy"] - exact) / np.linalg.norm(exact), wall


def characteristic(n, scheme):
    sc = fm.scene("channel", n=n, p0=1.0, grinding="compression-only", viscosity="constant",
                  eta0=1.0, scheme=scheme, max_iterations=1000)
    model, state, wall = timed(sc)
    x, y = (np.asarray(c) for c in model.grid.mesh.cellCenters)
    exact = characteristic_J(x, y, p0=sc.p0, g=sc.g, eta=sc.eta0, alpha=sc.alpha, J0=sc.J0)
    return np.abs(state["J"] - exact).sum() / np.abs(exact).sum(), wall


def paper_quantities(n, solver="coupled"):
    model, state, wall = timed(fm.scene("paper", n=n, solver=solver, max_iterations=100000,
                                        allow_inexact_grid=True))   # n = 25: outlet 0.44
    return {"outflow": model.disc.boundary_flow_rates(state.flux)[1],
            "max_p": float(state["p"].max())}, wall


def richardson(ns, values):
    """Observed order and extrapolated value from three grids refined by 2."""
    f1, f2, f3 = values[-3:]                  # coarse, medium, fine
    ratio = (f1 - f2) / (f2 - f3) if f2 != f3 else np.nan
    order = np.log(ratio) / np.log(2.0) if ratio > 0 else np.nan
    if not (np.isfinite(order) and order > 0.1):
        return order, np.nan             # not grid-convergent (e.g. a corner singularity)
    return order, f3 + (f3 - f2) / (2 ** order - 1)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out-dir", default=str(OUT))
    args = ap.parse_args(argv)
    out = pathlib.Path(args.out_dir)
    ns = [25, 50] if args.quick else [25, 50, 100, 200]
    simplec_max = 25 if args.quick else 50     # SIMPLEC's sweeps grow like n^2
    rows = []
    for solver in ("coupled", "simplec"):
        for n in ns:
            if solver == "simplec" and n > 100:
                continue
            err, wall = poiseuille(n, solver)
            rows.append(("poiseuille", solver, n, err, wall))
    for scheme in ("upwind", "tvd"):
        for n in ns:
            err, wall = characteristic(n, scheme)
            rows.append(("characteristic", scheme, n, err, wall))
    for inertia, solver in ((False, "coupled"), (True, "coupled"), (False, "simplec")):
        for n in ns:
            if n > (simplec_max if solver == "simplec" else 100):
                continue
            e = manufactured_errors(n, inertia=inertia, solver=solver)
            label = ("navier-stokes" if inertia else "stokes") + ("-simplec" if solver == "simplec" else "")
            rows.append(("manufactured-velocity", label, n, e["velocity"], e["wall_time_s"]))
    paper = [paper_quantities(n) for n in ns]
    paper_simplec = [paper_quantities(n, "simplec") for n in ns if n <= simplec_max]
    if len(ns) >= 3:
        for key in ("outflow", "max_p"):
            vals = [q[key] for q, _ in paper]
            order, ref = richardson(ns, vals)
            print(f"paper {key}: values {np.round(vals, 6)}; observed order {order:.2f}; "
                  f"Richardson estimate {ref:.6g}"
                  + ("" if np.isfinite(ref) else " (not grid-convergent: no error estimate)"))
            for n, (q, wall) in zip(ns, paper):
                rows.append((f"paper-{key}", "coupled", n, abs(q[key] - ref) / abs(ref), wall))
            for n, (q, wall) in zip(ns, paper_simplec):
                rows.append((f"paper-{key}", "simplec", n, abs(q[key] - ref) / abs(ref), wall))
    configs = sorted({(r[0], r[1]) for r in rows})
    err = np.full((len(configs), len(ns)), np.nan)
    wall = np.full_like(err, np.nan)
    for problem, config, n, e, w in rows:
        i = configs.index((problem, config))
        err[i, ns.index(n)] = e
        wall[i, ns.index(n)] = w
    labels = [f"{p}/{c}" for p, c in configs]
    ds = xr.Dataset(
        {"error": (("case", "n"), err, {"long_name": "relative error", "units": "1"}),
         "wall_time": (("case", "n"), wall, {"long_name": "wall time", "units": "s"})},
        coords={"case": labels, "n": ("n", ns, {"long_name": "cells per unit length"})},
        attrs={"fipymodel_version": fm.__version__, "quick": int(args.quick)})
    out.mkdir(parents=True, exist_ok=True)
    ds.to_netcdf(out / "work_precision.nc")
    print(f"{'case':<32}{'n':>5}{'error':>12}{'wall s':>9}")
    for i, label in enumerate(labels):
        for j, n in enumerate(ns):
            if np.isfinite(err[i, j]):
                print(f"{label:<32}{n:>5}{err[i, j]:>12.3e}{wall[i, j]:>9.2f}")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for i, label in enumerate(labels):
        ok = np.isfinite(err[i])
        ax.loglog(wall[i, ok], err[i, ok], "o-", label=label)
    ax.set_xlabel("wall time [s]")
    ax.set_ylabel("relative error")
    ax.set_title("work-precision")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "work_precision.png", dpi=120)
    print(f"written {out / 'work_precision.nc'} and work_precision.png")
    return ds


if __name__ == "__main__":
    main()
