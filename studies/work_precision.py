"""Error against run time (work-precision) for the verification problems.

    python studies/work_precision.py            # grids 25 ... 200
    python studies/work_precision.py --quick    # grids 25, 50 (a test runs this)
    python studies/work_precision.py --problems micropolar-channel --merge
                                                # one problem, merged into the tracked netCDF
    python studies/work_precision_plot.py       # redraw the PNG from the netCDF, no solve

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
  the same reference: 27 s at n = 50, hours at the paper's grid); Richardson
  needs three grids refined by 2, so the quick run, whose other problems use
  n = 25, 50, solves the paper on ``PAPER_QUICK`` (n = 10, 20, 40: multiples
  of 10, so the outlet is represented exactly) and without SIMPLEC (40 s at
  n = 20);
* ``micropolar-channel``: the micropolar channel (N L = 3), relative L2
  errors of vy and omega against Eringen's exact solution
  (fipymodel.verification.exact.micropolar_channel); coupled, and SIMPLEC up
  to n = 50 (quick: n = 25; sweeps grow like n^2: ~900 at n = 40);
* ``thermal-channel``: the heated channel (``channel-thermal``, beta = 0),
  relative L2 error of T against T = Pe Ec S^2 (L^4 - x^4) / (12 eta),
  S = g + p0 / H (:func:`thermal_channel_T`); coupled, and SIMPLEC up to
  n = 50 (not in the quick run: 14 s at n = 25);
* ``startup``: the start-up transient (``paper-startup``) marched to its early
  snapshots t = 0.00105, 0.0525, 0.105 with the default step control (dt
  doubling) and with time_tolerance 1e-1, 1e-2, 1e-3
  (``time_tolerance_study.py``'s marches from dt = 0.001); the error is the
  largest over vx, vy, p, J and the three snapshots of max|f - f_ref| /
  max|f_ref| against a Richardson reference 2 x(dt/2) - x(dt) from fixed
  steps on the same grid (``STARTUP_REFERENCE``), the wall time that of the
  march.  The largest is at t = 0.00105: the first step has no error estimate
  (``time_tolerance_study.py``), so the tolerance lowers it least.  Grids n <= 50 (the full run: n = 25, 50; n = 25 with
  allow_inexact_grid, as the paper's), the quick run n = 25 without
  time_tolerance 1e-3 (35 s; 1e-3 would add 10 s).

``--problems`` picks some of them; ``--merge`` replaces (or adds) their rows
in an existing ``work_precision.nc`` of the same mode and keeps the others.

Timing: each point is solved ``--repeat`` times (default 3) and the least wall
time is kept; each solver path first solves its coarsest grid once untimed, so
no cold start (first assembly, caches) is counted in its first point (the
start-up's marches follow its reference's on the same model: no warm-up).

Writes ``studies/output/work_precision.nc`` (dims: problem/config x n; the
per-case ``repeats``) and ``work_precision.png`` (``work_precision_plot.py``:
one panel per problem); prints the table.
"""

from __future__ import annotations

import argparse
import pathlib
import time
from collections.abc import Callable

import numpy as np
import xarray as xr

import fipymodel as fm
from fipymodel.verification.exact import characteristic_J, micropolar_channel, poiseuille_vy
from fipymodel.verification.manufactured import manufactured_errors
from fipymodel.output.provenance import command_line, global_attrs, without_coordinate_fill
from time_tolerance_study import EARLY, case as tolerance_march, error as field_error
from time_tolerance_study import richardson_reference
from work_precision_plot import load, plot

OUT = pathlib.Path(__file__).parent / "output"


def timed(scene):
    """Build and solve ``scene`` to a steady state: model, state and wall time."""
    t0 = time.perf_counter()
    model = fm.Model(scene)
    state, info = fm.solve_steady(model)
    return model, state, time.perf_counter() - t0


def best_of(solve: Callable[[], tuple], repeat: int) -> tuple:
    """``solve()`` returns (result, wall time); call it ``repeat`` times and
    return the last result and the least wall time."""
    if repeat < 1:
        raise ValueError(f"repeat={repeat!r}: must be an integer >= 1")
    best = np.inf
    for _ in range(repeat):
        result, wall = solve()
        best = min(best, wall)
    return result, best


def series(point: Callable[[int], tuple], ns, repeat: int) -> list[tuple]:
    """(n, result, least wall time) of ``point(n)`` on each grid of ``ns``; one
    untimed warm-up solve on the first grid first, so no cold start is counted."""
    ns = list(ns)
    if ns:
        point(ns[0])
    return [(n, *best_of(lambda: point(n), repeat)) for n in ns]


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


def relative_l2(value, exact) -> float:
    """||value - exact||_2 / ||exact||_2 over the cells."""
    return float(np.linalg.norm(value - exact) / np.linalg.norm(exact))


def micropolar_channel_errors(n, solver):
    """Relative L2 errors of vy and omega on ``channel-micropolar`` (N L = 3)
    against Eringen's solution with S = p0 / H + g, and the wall time."""
    sc = fm.scene("channel-micropolar", n=n, solver=solver, max_iterations=5000)
    model, state, wall = timed(sc)
    x = np.asarray(model.grid.mesh.cellCenters[0])
    vy, omega = micropolar_channel(x, S=sc.g + sc.p0 / sc.H, eta=sc.eta0, kappa=sc.kappa,
                                   gamma=sc.gamma, L=sc.L0)
    return {"vy": relative_l2(state["vy"], vy), "omega": relative_l2(state["omega"], omega)}, wall


def thermal_channel_T(x, *, Pe: float, Ec: float, S: float, eta: float, L: float = 0.5):
    """Fully developed T of the heated channel (beta = 0, docs/model.md section 10):
    T(x) = Pe Ec S^2 (L^4 - x^4) / (12 eta)."""
    return Pe * Ec * S ** 2 * (L ** 4 - np.asarray(x) ** 4) / (12 * eta)


def thermal_channel_error(n, solver):
    """Relative L2 error of T on ``channel-thermal`` (beta = 0) and the wall time."""
    sc = fm.scene("channel-thermal", n=n, solver=solver, max_iterations=5000)
    model, state, wall = timed(sc)
    x = np.asarray(model.grid.mesh.cellCenters[0])
    exact = thermal_channel_T(x, Pe=sc.Pe, Ec=sc.Ec, S=sc.g + sc.p0 / sc.H, eta=sc.eta0, L=sc.L0)
    return relative_l2(state["T"], exact), wall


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


def poiseuille_rows(ns, simplec_max, repeat=1):
    return [("poiseuille", solver, n, e, wall) for solver in ("coupled", "simplec")
            for n, e, wall in series(lambda m: poiseuille(m, solver),
                                     [m for m in ns if solver == "coupled" or m <= 100], repeat)]


def characteristic_rows(ns, simplec_max, repeat=1):
    return [("characteristic", scheme, n, e, wall) for scheme in ("upwind", "tvd")
            for n, e, wall in series(lambda m: characteristic(m, scheme), ns, repeat)]


def manufactured_velocity(n, inertia, solver):
    """Relative L2 error of the velocity of the manufactured solution, and the wall time."""
    e = manufactured_errors(n, inertia=inertia, solver=solver)
    return e["velocity"], e["wall_time_s"]


def manufactured_rows(ns, simplec_max, repeat=1):
    rows = []
    for inertia, solver in ((False, "coupled"), (True, "coupled"), (False, "simplec")):
        grids = [n for n in ns if n <= (simplec_max if solver == "simplec" else 100)]
        label = ("navier-stokes" if inertia else "stokes") + ("-simplec" if solver == "simplec" else "")
        rows += [("manufactured-velocity", label, n, e, wall) for n, e, wall in
                 series(lambda m: manufactured_velocity(m, inertia, solver), grids, repeat)]
    return rows


#: the paper's grids in the quick run (three, refined by 2, for Richardson)
PAPER_QUICK = [10, 20, 40]


def paper_rows(ns, simplec_max, repeat=1):
    rows = []
    if len(ns) < 3:                       # the quick run: see the module docstring
        ns, simplec_max = PAPER_QUICK, 0
    paper = series(paper_quantities, ns, repeat)
    paper_simplec = series(lambda m: paper_quantities(m, "simplec"),
                           [n for n in ns if n <= simplec_max], repeat)
    for key in ("outflow", "max_p"):
        vals = [q[key] for _, q, _ in paper]
        order, ref = richardson(ns, vals)
        print(f"paper {key}: values {np.round(vals, 6)}; observed order {order:.2f}; "
              f"Richardson estimate {ref:.6g}"
              + ("" if np.isfinite(ref) else " (not grid-convergent: no error estimate)"))
        rows += [(f"paper-{key}", solver, n, abs(q[key] - ref) / abs(ref), wall)
                 for solver, points in (("coupled", paper), ("simplec", paper_simplec))
                 for n, q, wall in points]
    return rows


def micropolar_channel_rows(ns, simplec_max, repeat=1):
    return [(f"micropolar-channel-{field}", solver, n, e, wall)
            for solver in ("coupled", "simplec")
            for n, errors, wall in series(lambda m: micropolar_channel_errors(m, solver),
                                          [m for m in ns if solver == "coupled" or m <= simplec_max],
                                          repeat)
            for field, e in errors.items()]


def thermal_channel_rows(ns, simplec_max, repeat=1):
    # SIMPLEC only in the full run (simplec_max = 50): at n = 25 it takes 14 s for the
    # coupled error to 0.2 % (6.69e-3 against 6.70e-3), too long for the quick test
    simplec = [n for n in ns if n <= simplec_max] if simplec_max >= 50 else []
    return [("thermal-channel", solver, n, e, wall)
            for solver, grids in (("coupled", ns), ("simplec", simplec))
            for n, e, wall in series(lambda m: thermal_channel_error(m, solver), grids, repeat)]


#: start-up configs: name -> time_tolerance (None: the default step control)
STARTUP = {"default": None, "tol-1e-1": 1e-1, "tol-1e-2": 1e-2, "tol-1e-3": 1e-3}
STARTUP_QUICK = ("default", "tol-1e-1", "tol-1e-2")
STARTUP_MAX_N = 50
#: Richardson reference of the early snapshots: (their indices, fixed step dt).  Finer
#: at t = 0.00105 (from rest) than time_tolerance_study.py's 2.1e-4 for all three, and
#: coarser later, where the flow changes slowly; measured at n = 25 against the same
#: reference from dt / 5 (t = 0.00105: dt = 1.05e-5; later: 2.1e-4) it is within 6.1e-5,
#: 3.1e-5, 1.2e-5, against >= 1.1e-2 for the marches; 18 s (2.1e-4 for all: 78 s)
STARTUP_REFERENCE = (((0,), 5.25e-5), ((1, 2), 1.05e-3))


def startup_reference(model) -> list[dict]:
    """The reference fields (``FIELDS`` of time_tolerance_study.py) at the early
    snapshots of ``model``'s scene, each from :func:`richardson_reference` with
    its ``STARTUP_REFERENCE`` step; prints the Richardson corrections."""
    times = list(model.scene.snapshots)[:EARLY]
    refs = [None] * len(times)
    for indices, dt in STARTUP_REFERENCE:
        states, corrections = richardson_reference(model, [times[i] for i in indices], dt)
        for i, state, c in zip(indices, states, corrections):
            refs[i] = state
            print(f"startup n={model.scene.n} reference t={times[i]:g}: fixed dt {dt:g} and "
                  f"{dt / 2:g}, Richardson correction {c:.2e}", flush=True)
    return refs


def startup_error(model, refs, time_tolerance):
    """One march to the early snapshots (``time_tolerance`` None: the default step
    control): the largest error against ``refs`` over the fields and snapshots, and
    the march's wall time."""
    times = list(model.scene.snapshots)[:EARLY]
    march = tolerance_march(model, times, time_tolerance, model.scene.dt)
    errors = [field_error(state, ref) for state, ref in zip(march["states"], refs)]
    print(f"startup n={model.scene.n} time_tolerance={time_tolerance}: {march['steps']} steps, "
          f"{march['wall']:.2f} s, error at t = {', '.join(f'{t:g}' for t in times)}: "
          + ", ".join(f"{e:.3e}" for e in errors), flush=True)
    return max(errors), march["wall"]


def startup_rows(ns, simplec_max, repeat=1):
    quick = len(ns) < 3                   # the quick run: its smallest grid, see the docstring
    rows = []
    for n in (ns[:1] if quick else [m for m in ns if m <= STARTUP_MAX_N]):
        model = fm.Model(fm.scene("paper-startup", n=n, allow_inexact_grid=True))
        refs = startup_reference(model)
        for config in STARTUP_QUICK if quick else STARTUP:
            e, wall = best_of(lambda: startup_error(model, refs, STARTUP[config]), repeat)
            rows.append(("startup", config, n, e, wall))
    return rows


#: problem name -> rows (problem, config, n, error, least wall time) on grids ns
PROBLEMS = {"poiseuille": poiseuille_rows, "characteristic": characteristic_rows,
            "manufactured": manufactured_rows, "paper": paper_rows,
            "micropolar-channel": micropolar_channel_rows,
            "thermal-channel": thermal_channel_rows, "startup": startup_rows}


def save(ds: xr.Dataset, path: pathlib.Path) -> None:
    """The table as CF-1.8 allows it: no text coordinate variable (the case names are the
    auxiliary coordinate ``case_name``, a char array; ``work_precision_plot.load`` reads
    it back), no 64-bit integers, Conventions."""
    out = ds.rename_vars({"case": "case_name"})
    out = out.assign_coords(n=("n", ds["n"].values.astype(np.int32), ds["n"].attrs))
    out["repeats"] = out["repeats"].astype(np.int32)
    out["case_name"].attrs["long_name"] = "problem/solver of the row"
    out.attrs.update(global_attrs("error against run time", command_line()))
    without_coordinate_fill(out).to_netcdf(path)


def merged(ds: xr.Dataset, path: pathlib.Path) -> xr.Dataset:
    """``ds``'s cases replace (or join) those of the netCDF at ``path``; the others stay."""
    old = load(path)
    if "repeats" not in old:               # written before --repeat: every point timed once
        old["repeats"] = ("case", np.ones(old.sizes["case"], dtype=int), ds["repeats"].attrs)
    if int(old.attrs.get("quick", 0)) != int(ds.attrs["quick"]):
        raise SystemExit(f"{path} has quick={old.attrs.get('quick')}: merge only the same mode")
    keep = old.drop_sel(case=[c for c in ds["case"].values if c in old["case"].values])
    out = xr.concat([keep, ds], dim="case", join="outer", combine_attrs="override")
    for name in ds.data_vars:
        out[name].attrs = ds[name].attrs           # the new run's descriptions
    entries = [h for h in old.attrs.get("history", "").split("; ") if h]
    entry = f"cases {', '.join(ds['case'].values)} merged (fipymodel {fm.__version__})"
    out.attrs["history"] = "; ".join(entries + [entry] * (entry not in entries))
    return out.sortby("case")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out-dir", default=str(OUT))
    ap.add_argument("--problems", nargs="+", choices=list(PROBLEMS), default=list(PROBLEMS))
    ap.add_argument("--merge", action="store_true",
                    help="keep the other cases of an existing work_precision.nc in --out-dir")
    ap.add_argument("--repeat", type=int, default=3,
                    help="solves per point; the least wall time is kept (default 3)")
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error(f"--repeat {args.repeat}: must be at least 1")
    out = pathlib.Path(args.out_dir)
    ns = [25, 50] if args.quick else [25, 50, 100, 200]
    simplec_max = 25 if args.quick else 50     # SIMPLEC's sweeps grow like n^2
    rows = [row for name in args.problems for row in PROBLEMS[name](ns, simplec_max, args.repeat)]
    if not rows:
        raise SystemExit(f"no case was solved for {', '.join(args.problems)} on n = {ns}")
    ns = sorted({r[2] for r in rows})         # the grids solved (the quick paper: its own)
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
         "wall_time": (("case", "n"), wall, {"long_name": "least wall time of the repeats",
                                             "units": "s"}),
         "repeats": ("case", np.full(len(labels), args.repeat),
                     {"long_name": "timed solves per point (after one warm-up solve)",
                      "units": "1"})},
        coords={"case": labels, "n": ("n", ns, {"long_name": "cells per unit length"})},
        attrs={"fipymodel_version": fm.__version__, "quick": int(args.quick)})
    out.mkdir(parents=True, exist_ok=True)
    if args.merge and (out / "work_precision.nc").is_file():
        ds = merged(ds, out / "work_precision.nc")
        labels, ns = list(ds["case"].values), list(ds["n"].values)
        err, wall = ds["error"].values, ds["wall_time"].values
    save(ds, out / "work_precision.nc")
    print(f"{'case':<36}{'n':>5}{'error':>12}{'wall s':>9}")
    for i, label in enumerate(labels):
        for j, n in enumerate(ns):
            if np.isfinite(err[i, j]):
                print(f"{label:<36}{n:>5}{err[i, j]:>12.3e}{wall[i, j]:>9.2f}")
    if not np.isfinite(ds["error"].values).any():
        # e.g. --problems paper alone, not grid-convergent (the corner singularity of p)
        print(f"written {out / 'work_precision.nc'}; no case has a finite error, so there "
              "is no work-precision figure to draw")
        return ds
    plot(ds, out / "work_precision.png")
    print(f"written {out / 'work_precision.nc'} and work_precision.png")
    return ds


if __name__ == "__main__":
    main()
