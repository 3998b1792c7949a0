"""Does micro-rotation slow the crusher's flow and grind more?  A kappa study.

    python studies/micropolar_kappa.py              # paper-micropolar, n = 100 (about a minute)
    python studies/micropolar_kappa.py --quick      # n = 20 (the tests)

The paper-micropolar scene with the vortex viscosity kappa / eta0 in
{0, 0.1, 0.3, 1, 3} at a fixed micropolar length ell = sqrt(gamma / kappa) =
0.03 H (a zipped sweep of kappa and gamma = kappa ell^2).  The spin layer is
1/N thick, N^2 = kappa (2 eta + kappa) / (gamma (eta + kappa)); the script
prints N h for the largest kappa at the smallest eta (eta0), which must be
<= 0.5 for the layer to be resolved.  Writes one netCDF
(``studies/output/micropolar/kappa.nc``) and a figure, and prints RESULT lines:
outflow rate, flux-weighted outlet J and max |omega| per kappa.
"""

from __future__ import annotations

import argparse
import math
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import fipymodel as fm
from fipymodel import plotting

RATIOS = (0.0, 0.1, 0.3, 1.0, 3.0)
ELL = 0.03


def outlet_J(ds) -> np.ndarray:
    """Flux-weighted mean J over the outlet faces, per case (``fm.outlet``)."""
    return fm.outlet(ds)["mean_J"].values


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="n = 20")
    ap.add_argument("--out-dir", type=pathlib.Path,
                    default=pathlib.Path(__file__).parent / "output" / "micropolar")
    args = ap.parse_args(argv)
    n = 20 if args.quick else 100
    base = fm.scene("paper-micropolar", n=n)
    kappa = [r * base.eta0 for r in RATIOS]
    gamma = [k * ELL ** 2 for k in kappa]
    k_max, eta = kappa[-1], base.eta0
    N = math.sqrt(k_max * (2 * eta + k_max) / (gamma[-1] * (eta + k_max)))
    print(f"largest kappa {k_max:g}: N = {N:.1f}, N h = {N / n:.2f} (resolved if <= 0.5)")
    study = fm.sweep(base, zipped={"kappa": kappa, "gamma": gamma}, zip_dim="case",
                     progress=False)
    args.out_dir.mkdir(parents=True, exist_ok=True)
    study.drop_vars("case_scene").to_netcdf(args.out_dir / f"kappa_n{n}.nc")
    J_out = outlet_J(study)
    # kappa = 0 leaves the spin balance out: no omega (NaN) for that case
    omega = np.array([np.nanmax(np.abs(w)) if np.isfinite(w).any() else np.nan
                      for w in study["omega"].values])
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.2))
    for ax, values, label in zip(axes, (study["outflow_rate"].values, J_out, omega),
                                 ("outflow rate", "outlet J (flux-weighted)", "max |omega|")):
        ax.plot(RATIOS, values, "o-")
        ax.set(xlabel="kappa / eta0", ylabel=label)
    fig.suptitle(f"paper-micropolar, n = {n}, micropolar length {ELL} H")
    fig.tight_layout()
    print("written", plotting.save(fig, args.out_dir / f"kappa_n{n}.png"))
    for r, q, j, w in zip(RATIOS, study["outflow_rate"].values, J_out, omega):
        print(f"RESULT kappa_ratio={r:g} outflow={q:.6g} outlet_J={j:.6g} max_omega={w:.4g}")


if __name__ == "__main__":
    main()
