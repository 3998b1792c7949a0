"""Time error of the start-up transient against its time step (the error-against-run-time
table's transient rows).

    python studies/transient_time_error.py                 # paper-startup n = 40, scales 1 ... 1/8
    python studies/transient_time_error.py --quick         # n = 20, scales 1, 1/2, 1/4 (a test)

``paper-startup`` (implicit Euler, the adaptive step: dt0 = 0.001 doubling up
to dt_max = 10, cut to land on the paper's snapshot times) is marched with
every step scaled by s: dt0 s and dt_max s.  The finest scale is the
reference; each coarser run's error at each snapshot is the largest relative
field difference max|f_s - f_ref| / max|f_ref| over vx, vy, p and J (the same
grid: the time error alone).  The observed order per snapshot is
log2(d_1 / d_2), d_k the difference between the k-th and the next run (the
three coarsest, each step halved); the time error of the default
run (s = 1) is its difference from the reference times 2^p / (2^p - 1)
(Richardson, with the measured p; 4/3 for a dt/4 reference at p = 1), and
none where the differences do not fall with dt (the late snapshots: there
they are the spread of the nonlinear solve at its tolerance, ~1e-6).

Writes ``studies/output/transient_time_error.nc`` (dims scale x time: the
error of each field, the run's wall time, steps and Newton iterations) and
prints the table and ``RESULT`` lines.
"""

from __future__ import annotations

import argparse
import pathlib
import time

import numpy as np
import xarray as xr

import fipymodel as fm
from fipymodel.output.provenance import command_line, global_attrs, without_coordinate_fill

OUT = pathlib.Path(__file__).parent / "output"
FIELDS = ("vx", "vy", "p", "J")


def march(n: int, scale: float) -> tuple[xr.Dataset, float]:
    """``paper-startup`` on grid ``n`` with every time step scaled by ``scale``; wall time."""
    base = fm.scene("paper-startup", n=n)
    t0 = time.perf_counter()
    ds = fm.solve(base.replace(dt=base.dt * scale, dt_max=base.dt_max * scale))
    return ds, time.perf_counter() - t0


def field_errors(ds: xr.Dataset, ref: xr.Dataset) -> dict[str, np.ndarray]:
    """Per snapshot: max|f - f_ref| / max|f_ref| of each field (over the medium's cells)."""
    out = {}
    for name in FIELDS:
        diff = np.abs(ds[name] - ref[name]).max(dim=("y", "x"))
        out[name] = (diff / np.abs(ref[name]).max(dim=("y", "x"))).values
    return out


def study(n: int, scales: list[float]) -> xr.Dataset:
    """Every scale's run against the finest one (the last of the sorted ``scales``)."""
    scales = sorted(scales, reverse=True)
    if len(scales) < 2:
        raise ValueError(f"scales={scales}: need at least two (the finest is the reference)")
    runs = []
    for s in scales:
        ds, wall = march(n, s)
        print(f"scale {s:g}: {ds.attrs['steps']} steps, {ds.attrs['iterations']} Newton "
              f"iterations, {wall:.1f} s, {ds.attrs['reason']}", flush=True)
        runs.append((s, ds, wall))
    ref = runs[-1][1]
    times = ref["time"].values
    errors = {name: np.full((len(scales), len(times)), np.nan) for name in FIELDS}
    for k, (_, ds, _) in enumerate(runs[:-1]):
        for name, e in field_errors(ds, ref).items():
            errors[name][k] = e
    out = xr.Dataset(
        {f"error_{name}": (("scale", "time"), errors[name],
                           {"long_name": f"max|{name} - {name}_ref| / max|{name}_ref|",
                            "units": "1"}) for name in FIELDS},
        coords={"scale": ("scale", scales, {"long_name": "time-step scale (dt0 and dt_max)",
                                            "units": "1"}),
                "time": ("time", times, {"long_name": "snapshot time", "units": "1"})})
    for key, values, dtype, long_name in (
            ("wall_time_s", [w for _, _, w in runs], float, "wall time of the march"),
            ("steps", [d.attrs["steps"] for _, d, _ in runs], np.int32, "time steps taken"),
            ("newton_iterations", [d.attrs["iterations"] for _, d, _ in runs], np.int32,
             "Newton iterations (all steps)")):
        out[key] = ("scale", np.asarray(values, dtype=dtype),   # CF-1.8: no 64-bit integers
                    {"long_name": long_name, "units": "s" if key == "wall_time_s" else "1"})
    worst = np.max([errors[name] for name in FIELDS], axis=0)
    out["error"] = (("scale", "time"), worst, {"long_name": "largest field error", "units": "1"})
    if len(scales) >= 3:
        # the order from consecutive runs, |f_1 - f_1/2| / |f_1/2 - f_1/4|: free of the
        # reference's own error
        steps = [np.max([e for e in field_errors(runs[k][1], runs[k + 1][1]).values()], axis=0)
                 for k in (0, 1)]
        order = np.log2(steps[0] / steps[1]) / np.log2(scales[0] / scales[1])
        out["observed_order"] = ("time", order, {"long_name": "observed order in dt",
                                                 "units": "1"})
        factor = (scales[0] / scales[-1]) ** order
        # no estimate where the differences do not fall with dt: they are the nonlinear
        # solve's own spread (tolerance 1e-8), not a time error
        estimate = np.where(order > 0.1, worst[0] * factor / (factor - 1), np.nan)
        out["default_error"] = ("time", estimate,
                                {"long_name": "Richardson estimate of the s = 1 run's time error",
                                 "units": "1"})
    out.attrs.update(global_attrs("paper-startup: snapshot error against the time step",
                                  command_line()))
    out.attrs.update(scene="paper-startup", n=n, reference_scale=scales[-1])
    return without_coordinate_fill(out)


def report(out: xr.Dataset) -> None:
    print(f"\npaper-startup n = {out.attrs['n']}, reference: scale {out.attrs['reference_scale']:g}")
    print("scale  steps  its   wall s   " + "  ".join(f"t={t:<9.4g}" for t in out.time.values))
    for k, s in enumerate(out.scale.values[:-1]):
        errs = "  ".join(f"{e:<11.2e}" for e in out["error"].values[k])
        print(f"{s:<6g} {int(out.steps[k]):>5} {int(out.newton_iterations[k]):>4} "
              f"{float(out.wall_time_s[k]):>8.1f}   {errs}")
    if "observed_order" in out:
        print("order  " + " " * 21 + "  ".join(f"{p:<11.2f}" for p in out.observed_order.values))
        print("s = 1 time error (Richardson) "
              + "  ".join(f"{e:.2e}" for e in out.default_error.values)
              + "\n(nan: the differences do not fall with dt; they are the nonlinear solve's "
                "spread, not a time error)")
    for k, s in enumerate(out.scale.values[:-1]):
        print(f"RESULT scale={s:g} n={out.attrs['n']} wall_s={float(out.wall_time_s[k]):.2f} "
              + " ".join(f"err_t{t:g}={e:.3e}" for t, e in zip(out.time.values,
                                                           out["error"].values[k])))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=40, help="grid (cells per unit length)")
    ap.add_argument("--scales", type=float, nargs="+", default=[1.0, 0.5, 0.25, 0.125],
                    help="time-step scales; the smallest is the reference")
    ap.add_argument("--quick", action="store_true", help="n = 20, scales 1, 1/2, 1/4")
    ap.add_argument("--out", type=pathlib.Path, default=OUT / "transient_time_error.nc")
    args = ap.parse_args(argv)
    n, scales = (20, [1.0, 0.5, 0.25]) if args.quick else (args.n, args.scales)
    out = study(n, scales)
    report(out)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    out.to_netcdf(args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
