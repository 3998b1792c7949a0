"""The error-against-run-time figure of ``work_precision.py``, drawn from its netCDF.

    python studies/work_precision_plot.py      # studies/output/work_precision.nc -> .png

One log-log panel per problem (the part of a case label before "/"), error
against wall time; each solver path has one colour and marker on every panel
and one entry in the figure legend below the panels; the number at the end of
each line is the observed order p of the error in h (least-squares fit of
log error against log n, error ~ h^p).  Problems without a finite error (the
paper's max p has no Richardson limit) get no panel and are named in the
footnote.  The start-up transient's panel (``startup``) has one line per
time-step control (default dt doubling, ``time_tolerance`` 1e-1, 1e-2, 1e-3)
over the grids, a grey dotted line through each grid's points (labelled
n = ...), and no order at the line ends: its error is the time error against
a reference on the same grid, not a discretisation error in h
(``NO_ORDER``).  No fipymodel import: redrawing costs no solve.
"""

from __future__ import annotations

import argparse
import math
import pathlib

import numpy as np
import xarray as xr

OUT = pathlib.Path(__file__).parent / "output"

#: solver path (the part of a case label after "/") -> legend label, colour, marker
PATHS = {"coupled": ("coupled Newton", "C0", "o"),
         "stokes": ("coupled Newton", "C0", "o"),
         "navier-stokes": ("coupled Newton, with inertia", "C2", "^"),
         "simplec": ("SIMPLEC", "C1", "s"),
         "stokes-simplec": ("SIMPLEC", "C1", "s"),
         "upwind": ("coupled, upwind J", "C4", "v"),
         "tvd": ("coupled, TVD J", "C3", "D"),
         "default": ("default dt control (doubling)", "C7", "x"),
         "tol-1e-1": ("time_tolerance 1e-1", "C5", "<"),
         "tol-1e-2": ("time_tolerance 1e-2", "C6", ">"),
         "tol-1e-3": ("time_tolerance 1e-3", "C9", "d")}
SPARE = [(f"C{k}", marker) for k, marker in zip(range(5, 10), "PX*hp")]

#: problem -> panel title, in panel order (other problems follow, titled by their name)
TITLES = {"poiseuille": "Poiseuille channel, L2 of vy",
          "characteristic": "characteristic J, L1 of J",
          "manufactured-velocity": "manufactured solution (funnel mask), L2 of v",
          "paper-outflow": "paper scene, outflow rate (vs Richardson)",
          "paper-max_p": "paper scene, max p (vs Richardson)",
          "micropolar-channel-vy": "micropolar channel, L2 of vy",
          "micropolar-channel-omega": "micropolar channel, L2 of omega",
          "thermal-channel": "heated channel, L2 of T",
          "startup": "start-up transient, max over t <= 0.105"}

#: problems whose error is no discretisation error in h: no fitted order drawn
NO_ORDER = {"startup"}


def split_case(case: str) -> tuple[str, str]:
    """``"problem/path"`` -> (problem, path)."""
    problem, _, path = str(case).rpartition("/")
    return (problem, path) if problem else (path, "")


def path_styles(paths) -> dict[str, tuple[str, str, str]]:
    """Legend label, colour and marker of each solver path: the fixed ones from
    ``PATHS``, any other in turn from ``SPARE`` (sorted by name, so the same
    dataset always draws the same)."""
    paths = sorted(set(paths))
    spare = iter(SPARE * (1 + len(paths) // len(SPARE)))
    return {p: PATHS.get(p) or (p, *next(spare)) for p in paths}


def observed_order(n, error) -> float:
    """p of error ~ n^(-p), a least-squares fit over the finite points (nan below two)."""
    ok = np.isfinite(error) & (np.asarray(error) > 0)
    if ok.sum() < 2:
        return math.nan
    return float(-np.polyfit(np.log(np.asarray(n)[ok]), np.log(np.asarray(error)[ok]), 1)[0])


def timing(ds: xr.Dataset, cases) -> str:
    """How the drawn times were taken, from the per-case ``repeats`` (absent: once);
    a study merged from runs with different ``--repeat`` names the smaller groups."""
    def how(repeat):
        return ("one solve per point" if repeat == 1
                else f"least of {repeat} solves per point after a warm-up")
    groups = {}
    for case in cases:
        repeat = int(ds["repeats"].sel(case=case)) if "repeats" in ds else 1
        groups.setdefault(repeat, set()).add(split_case(case)[0])
    common = max(groups, key=lambda r: len(groups[r]))
    others = [f"{how(r)} for {', '.join(sorted(groups[r]))}" for r in sorted(groups) if r != common]
    return ", ".join(others + [how(common) + (" for the others" if others else "")])


def grid_lines(ax, ds: xr.Dataset, cases) -> None:
    """A grey dotted line through the points of ``cases`` on each grid, in order of
    wall time, labelled n = ... at its slowest point (no legend entry)."""
    for n in ds["n"].values:
        wall = ds["wall_time"].sel(case=cases, n=n).values
        err = ds["error"].sel(case=cases, n=n).values
        ok = np.isfinite(err) & np.isfinite(wall)
        if ok.sum() < 2:
            continue
        order = np.argsort(wall[ok])
        ax.loglog(wall[ok][order], err[ok][order], ":", color="0.5", lw=1, zorder=1,
                  label="_grid")
        ax.annotate(f"n = {int(n)}", (wall[ok][order][-1], err[ok][order][-1]), xytext=(0, -12),
                    textcoords="offset points", color="0.4", fontsize=8, ha="right")


def figure(ds: xr.Dataset, ncols: int = 4):
    """The work-precision figure of ``ds`` (``error`` and ``wall_time`` on
    (case, n)): one axes per problem with a finite error."""
    import matplotlib.pyplot as plt
    cases = [str(c) for c in ds["case"].values
             if np.isfinite(ds["error"].sel(case=c).values).any()]
    rank = {problem: k for k, problem in enumerate(TITLES)}
    problems = sorted({split_case(c)[0] for c in cases}, key=lambda p: (rank.get(p, len(rank)), p))
    empty = sorted({split_case(c)[0] for c in ds["case"].values} - set(problems))
    styles = path_styles(split_case(c)[1] for c in cases)
    ncols = max(1, min(ncols, len(problems)))
    nrows = max(1, math.ceil(len(problems) / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(max(4.2 * ncols, 8.4), 3.5 * nrows + 0.9),
                             layout="constrained", squeeze=False)
    for ax in axes.flat[len(problems):]:
        ax.remove()
    n = ds["n"].values
    for ax, problem in zip(axes.flat, problems):
        for case in (c for c in cases if split_case(c)[0] == problem):
            label, colour, marker = styles[split_case(case)[1]]
            err, wall = ds["error"].sel(case=case).values, ds["wall_time"].sel(case=case).values
            ok = np.isfinite(err) & np.isfinite(wall)
            ax.loglog(wall[ok], err[ok], marker=marker, color=colour, label=label)
            order = math.nan if problem in NO_ORDER else observed_order(n, err)
            if np.isfinite(order):
                ax.annotate(f"{order:.1f}", (wall[ok][-1], err[ok][-1]), xytext=(5, 2),
                            textcoords="offset points", color=colour, fontsize=9,
                            fontweight="bold")
        if problem in NO_ORDER:
            grid_lines(ax, ds, [c for c in cases if split_case(c)[0] == problem])
        ax.margins(x=0.15, y=0.1)
        ax.set_title(TITLES.get(problem, problem), fontsize=10)
        ax.set(xlabel="wall time [s]", ylabel="relative error")
        ax.grid(True, which="major", alpha=0.3)
    handles = {}
    for ax in axes.flat[:len(problems)]:
        for line, label in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(label, line)
    order = [label for label, _, _ in PATHS.values()]
    handles = dict(sorted(handles.items(), key=lambda item: (
        order.index(item[0]) if item[0] in order else len(order), item[0])))
    fig.legend(list(handles.values()), list(handles.keys()), loc="outside lower center",
               ncols=min(len(handles), 6), frameon=False)
    note = (f"grids n = {', '.join(str(int(m)) for m in n)}; wall time: {timing(ds, cases)}\n"
            "number at each line end: observed order p (error ~ h^p, fitted over the grids)")
    if set(problems) & NO_ORDER:
        note += f" (none on {', '.join(sorted(set(problems) & NO_ORDER))}: a time error)"
    if empty:
        note += f"; no finite error, not drawn: {', '.join(empty)}"
    fig.suptitle(f"error against run time\n{note}", fontsize=9)
    return fig


def load(path) -> xr.Dataset:
    """The table of ``work_precision.py`` (its ``save``), indexed by case name."""
    ds = xr.load_dataset(path)
    if "case_name" in ds.coords:
        ds = ds.rename_vars({"case_name": "case"}).set_xindex("case")
    return ds


def plot(ds: xr.Dataset, path: pathlib.Path) -> pathlib.Path:
    """Draw ``figure(ds)`` to ``path`` (PNG)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig = figure(ds)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return pathlib.Path(path)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("nc", nargs="?", default=str(OUT / "work_precision.nc"))
    ap.add_argument("png", nargs="?", help="default: the netCDF's name with .png")
    args = ap.parse_args(argv)
    png = args.png or str(pathlib.Path(args.nc).with_suffix(".png"))
    print("written", plot(load(args.nc), pathlib.Path(png)))


if __name__ == "__main__":
    main()
