"""How much does compaction change the paper's conclusions?  A K x delta study.

    python studies/compaction_study.py            # paper-compressible, n = 50 (about 20 s)
    python studies/compaction_study.py --quick    # n = 20, K in {10, 1e3}, delta in {0, 0.5}

The paper scene as a compressible medium (docs/model.md section 15) with the
compaction modulus K in {10, 100, 1e3} and the packing gain delta in
{0, 0.2, 0.5}, against the incompressible paper scene at the same grid.
Recorded per case: the mass outflow rate (the feed's density is 1, so it is
also the feed's volume flow), the volume outflow, the flux-weighted outlet J,
the outlet density and the largest pressure.  Writes
``studies/output/compaction/compaction_n{n}.nc`` (dimensions K and delta, the
incompressible numbers as attributes), a figure, a markdown table and RESULT
lines for the tests.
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

KS = (10.0, 100.0, 1000.0)
DELTAS = (0.0, 0.2, 0.5)
QUICK_KS, QUICK_DELTAS = (10.0, 1000.0), (0.0, 0.5)
#: (variable, label) of the recorded numbers, in the figure's and the table's order
QUANTITIES = (("mass_outflow_rate", "mass outflow rate"),
              ("outflow_rate", "volume outflow rate"),
              ("outlet_J", "outlet J (flux-weighted)"),
              ("outlet_density", "outlet density"),
              ("max_p", "largest pressure"))


def numbers(ds: xr.Dataset) -> dict[str, float]:
    out = fm.outlet(ds)
    return {"mass_outflow_rate": float(out.get("mass_outflow_rate", out["outflow_rate"])),
            "outflow_rate": float(out["outflow_rate"]), "outlet_J": float(out["mean_J"]),
            "outlet_density": float(out["density"]) if "density" in out else 1.0,
            "max_p": float(np.nanmax(ds["p"].values))}


def compaction_study(n: int, ks=KS, deltas=DELTAS) -> xr.Dataset:
    """The K x delta cases of paper-compressible at grid ``n`` and the incompressible
    paper scene's numbers (attributes ``incompressible_*``)."""
    base = fm.scene("paper-compressible", n=n)
    table = {name: np.full((len(ks), len(deltas)), np.nan) for name, _ in QUANTITIES}
    for i, K in enumerate(ks):
        for j, delta in enumerate(deltas):
            ds = fm.solve(base.replace(K=K, delta=delta), progress=False)
            if ds.attrs["converged"] != 1:
                raise RuntimeError(f"K = {K}, delta = {delta}: {ds.attrs['reason']}")
            for name, value in numbers(ds).items():
                table[name][i, j] = value
    reference = numbers(fm.solve(fm.scene("paper", n=n), progress=False))
    study = xr.Dataset(
        {name: (("K", "delta"), values, {"long_name": dict(QUANTITIES)[name], "units": "1"})
         for name, values in table.items()},
        coords={"K": ("K", np.asarray(ks), {"long_name": "compaction modulus", "units": "1"}),
                "delta": ("delta", np.asarray(deltas),
                          {"long_name": "packing gain of ground grains", "units": "1"})},
        attrs={"Conventions": "CF-1.8", "title": f"compaction study of the paper scene, n = {n}",
               "history": f"python studies/compaction_study.py{' --quick' if n == 20 else ''}",
               "source": f"fipymodel {fm.__version__}", "n": np.int32(n),
               "scene": base.name,
               **{f"incompressible_{k}": v for k, v in reference.items()}})
    return study


def figure(study: xr.Dataset):
    """One panel per number against delta, a line per K, the incompressible value dashed."""
    fig, axes = plt.subplots(1, len(QUANTITIES), figsize=(17, 3.4))
    for ax, (name, label) in zip(axes, QUANTITIES):
        for K in study["K"].values:
            ax.plot(study["delta"], study[name].sel(K=K), "o-", label=f"K = {K:g}")
        ax.axhline(study.attrs[f"incompressible_{name}"], color="k", ls="--",
                   label="incompressible")
        ax.set(xlabel="delta", ylabel=label)
    axes[0].legend()
    fig.suptitle(f"paper-compressible against the incompressible paper scene, n = {int(study.attrs['n'])}")
    fig.tight_layout()
    return fig


def table(study: xr.Dataset) -> str:
    heads = " | ".join(label for _, label in QUANTITIES)
    lines = [f"| K | delta | {heads} |", "|" + " --- |" * (2 + len(QUANTITIES))]
    lines.append("| incompressible | | " + " | ".join(
        f"{study.attrs[f'incompressible_{name}']:.4g}" for name, _ in QUANTITIES) + " |")
    for K in study["K"].values:
        for delta in study["delta"].values:
            case = study.sel(K=K, delta=delta)
            lines.append(f"| {K:g} | {delta:g} | " + " | ".join(
                f"{float(case[name]):.4g}" for name, _ in QUANTITIES) + " |")
    return "\n".join(lines)


def main(argv=None) -> xr.Dataset:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="n = 20, a 2 x 2 study")
    ap.add_argument("--out-dir", type=pathlib.Path,
                    default=pathlib.Path(__file__).parent / "output" / "compaction")
    args = ap.parse_args(argv)
    n = 20 if args.quick else 50
    study = compaction_study(n, *((QUICK_KS, QUICK_DELTAS) if args.quick else (KS, DELTAS)))
    args.out_dir.mkdir(parents=True, exist_ok=True)
    study.to_netcdf(args.out_dir / f"compaction_n{n}.nc",
                    encoding={"K": {"_FillValue": None}, "delta": {"_FillValue": None}})
    print("written", plotting.save(figure(study), args.out_dir / f"compaction_n{n}.png"))
    print(table(study))
    for K in study["K"].values:
        for delta in study["delta"].values:
            case = study.sel(K=K, delta=delta)
            values = " ".join(f"{name}={float(case[name]):.6g}" for name, _ in QUANTITIES)
            print(f"RESULT K={K:g} delta={delta:g} {values}")
    print("RESULT K=inf delta=0 " + " ".join(
        f"{name}={study.attrs[f'incompressible_{name}']:.6g}" for name, _ in QUANTITIES))
    return study


if __name__ == "__main__":
    main()
