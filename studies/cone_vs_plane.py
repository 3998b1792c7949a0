"""The plane funnel against the cone crusher of the same section: how much does the
round geometry change the paper's answers?

    python studies/cone_vs_plane.py              # n = 100 (about a minute)
    python studies/cone_vs_plane.py --quick      # n = 20 (the tests)

The paper scene (a plane section, per length of depth) and ``cone-crusher``
(the same section revolved about its axis: radius L, outlet radius L0, the
same laws and values) are solved at one grid.  Compared: the outflow (volume
flow per depth, or of the full turn), the mean outlet speed (outflow over the
outlet's area: 2 L0 per depth, or pi L0^2), the residence time (the medium's
volume over the outflow), the flux-weighted outlet J, the largest pressure,
and the dead zone: the share of the medium's volume (h^2, or 2 pi r h^2 per
cell) where the speed is below DEAD_SPEED of the mean inlet speed.  Writes
``studies/output/cone_vs_plane/cone_vs_plane_n{n}.nc`` (the numbers along a
``geometry`` dimension, with both scenes' provenance), a figure of J and the
speed with the dead zone outlined, and a markdown table (printed, with RESULT
lines for the tests).
"""

from __future__ import annotations

import argparse
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import xarray as xr

import fipymodel as fm
from fipymodel import plotting

#: the dead zone: speed below this share of the mean inlet speed
DEAD_SPEED = 0.1
#: (name, long_name) of the compared numbers, in the table's order
NUMBERS = (("outflow_rate", "volume outflow (per depth; the full turn for the cone)"),
           ("outlet_speed", "mean outlet speed, outflow over the outlet's area"),
           ("residence_time", "the medium's volume over the outflow"),
           ("outlet_J", "flux-weighted mean J over the outlet"),
           ("max_p", "largest pressure"),
           ("dead_fraction", f"share of the volume slower than {DEAD_SPEED:g} x the mean "
                             "inlet speed"))
SCENES = {"plane": "paper", "axisymmetric": "cone-crusher"}


def cell_volumes(ds: xr.Dataset) -> np.ndarray:
    """Each grid cell's volume: h^2 (per depth), or 2 pi r h^2 (the full turn)."""
    h = float(ds.attrs["h"])
    r = np.broadcast_to(ds["x"].values, ds["mask"].shape)
    turn = 2 * np.pi * r if ds.attrs["geometry"] == "axisymmetric" else 1.0
    return np.where(ds["mask"].values == 1, h * h * turn, 0.0)


def numbers(ds: xr.Dataset) -> dict[str, float]:
    """The compared numbers of one result (see the module docstring)."""
    L0, L = float(ds.attrs["L0"]), float(ds.attrs["L"])
    round_ = ds.attrs["geometry"] == "axisymmetric"
    out = fm.outlet(ds)
    Q = float(out["outflow_rate"])
    V = cell_volumes(ds)
    speed = np.hypot(ds["vx"].values, ds["vy"].values)
    inlet_speed = Q / (np.pi * L ** 2 if round_ else 2 * L)
    dead = np.where(np.isfinite(speed) & (speed < DEAD_SPEED * inlet_speed), V, 0.0)
    return {"outflow_rate": Q, "outlet_speed": Q / (np.pi * L0 ** 2 if round_ else 2 * L0),
            "residence_time": V.sum() / Q, "outlet_J": float(out["mean_J"]),
            "max_p": float(np.nanmax(ds["p"].values)), "dead_fraction": dead.sum() / V.sum()}


def compare(n: int) -> tuple[xr.Dataset, dict[str, xr.Dataset]]:
    """Both scenes at grid ``n``: the numbers along ``geometry``, and the results."""
    results = {g: fm.solve(fm.scene(name, n=n), progress=False) for g, name in SCENES.items()}
    for g, ds in results.items():
        if ds.attrs["converged"] != 1:
            raise RuntimeError(f"{SCENES[g]} at n = {n} did not converge: {ds.attrs['reason']}")
    found = {g: numbers(ds) for g, ds in results.items()}
    study = xr.Dataset(
        {name: (("geometry",), [found[g][name] for g in SCENES], {"long_name": long, "units": "1"})
         for name, long in NUMBERS},
        coords={"geometry": ("geometry", np.array(list(SCENES), dtype=object),
                             {"long_name": "the section: plane, or revolved about its axis"})},
        attrs={"Conventions": "CF-1.8", "title": f"plane funnel against cone crusher, n = {n}",
               "history": f"python studies/cone_vs_plane.py{' --quick' if n == 20 else ''}",
               "source": f"fipymodel {fm.__version__}", "n": np.int32(n),
               **{f"scene_{g}": ds.attrs["scene"] for g, ds in results.items()}})
    study["geometry"].encoding["dtype"] = "S1"
    return study, results


def figure(results: dict[str, xr.Dataset], n: int):
    """J and the speed of both sections (the plane's right half beside the cone's half
    section), the dead zone outlined."""
    fig, axes = plt.subplots(2, 2, figsize=(9, 8))
    for column, (g, ds) in enumerate(results.items()):
        half = ds.sel(x=slice(0.0, None)) if g == "plane" else ds
        plotting.field_map(half, "J", ax=axes[0, column])
        speed = np.hypot(half["vx"], half["vy"])
        mesh = axes[1, column].pcolormesh(half["x"], half["y"], speed, shading="nearest")
        fig.colorbar(mesh, ax=axes[1, column], label="speed |v|")
        Q = numbers(ds)["outflow_rate"]
        L = float(ds.attrs["L"])
        inlet_speed = Q / (np.pi * L ** 2 if g == "axisymmetric" else 2 * L)
        axes[1, column].contour(half["x"], half["y"], speed.fillna(np.inf),
                                levels=[DEAD_SPEED * inlet_speed], colors="w")
        axes[1, column].set(aspect="equal", xlabel="x (r)", ylabel="y",
                            title=f"{SCENES[g]}: speed; white: {DEAD_SPEED:g} x inlet speed")
        axes[0, column].set_title(f"{SCENES[g]} ({g}): J")
    fig.suptitle(f"plane funnel and cone crusher of the same section, n = {n}")
    fig.tight_layout()
    return fig


def table(study: xr.Dataset) -> str:
    """The numbers as a markdown table, with the cone's ratio to the plane."""
    lines = ["| quantity | plane (paper) | cone (cone-crusher) | cone / plane |",
             "| --- | --- | --- | --- |"]
    for name, long in NUMBERS:
        plane, cone = (float(study[name].sel(geometry=g)) for g in SCENES)
        lines.append(f"| {long} | {plane:.4g} | {cone:.4g} | {cone / plane:.3g} |")
    return "\n".join(lines)


def main(argv=None) -> xr.Dataset:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="n = 20")
    ap.add_argument("--out-dir", type=pathlib.Path,
                    default=pathlib.Path(__file__).parent / "output" / "cone_vs_plane")
    args = ap.parse_args(argv)
    n = 20 if args.quick else 100
    study, results = compare(n)
    args.out_dir.mkdir(parents=True, exist_ok=True)
    study.to_netcdf(args.out_dir / f"cone_vs_plane_n{n}.nc")
    print("written", plotting.save(figure(results, n), args.out_dir / f"cone_vs_plane_n{n}.png"))
    print(table(study))
    for g in SCENES:
        values = " ".join(f"{name}={float(study[name].sel(geometry=g)):.6g}" for name, _ in NUMBERS)
        print(f"RESULT geometry={g} {values}")
    return study


if __name__ == "__main__":
    main()
