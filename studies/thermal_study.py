"""Does heating thin the medium enough to change the grinding?  A beta x Ec study.

    python studies/thermal_study.py              # paper-thermal, n = 100 (a few minutes)
    python studies/thermal_study.py --quick      # n = 20, beta in {0, 3}, Ec in {1.35e-3, 1}
                                                 # (the tests, ~10 s)

The paper-thermal scene (Pe = 1e3) with the thinning exponent beta in
{0, 1, 3} (eta(J, T) = eta(J) exp(-beta T)) and the heating number Ec in
{1.35e-3, 0.1, 1}: the scene's realistic Ec = U0^2 / (c dT) heats by
mK, the larger ones by a temperature rise T = O(1) (tenths of the reference
difference and more), where exp(-beta T) matters.  With the homogeneous
T = 0 inlet and walls, T / Ec solves a problem in which Ec enters only as
beta Ec (the source is Ec Phi): the flow depends on the product beta Ec =
b U0^2 / c, b = -d ln(eta) / d(temperature) per kelvin.  A case above a thermal
fold has no steady state: it is kept as NaN with its stop reason
(``no-steady-state``) and message, and the study goes on.  Writes one
netCDF (``studies/output/thermal/thermal_n100.nc``, dimensions beta and Ec)
and a figure, and prints RESULT lines: outflow rate, flux-weighted outlet J,
outlet mean T, max T and the dissipated power int Phi dV per case.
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
from micropolar_kappa import outlet_J

BETAS = (0.0, 1.0, 3.0)
ECS = (1.35e-3, 0.1, 1.0)
#: the quick run's corners of the study (9 cases at n = 20 take 15 s)
QUICK_BETAS, QUICK_ECS = (0.0, 3.0), (1.35e-3, 1.0)
#: (variable, axis label, y scale) of the recorded quantities, in the figure's order
QUANTITIES = (("outflow_rate", "outflow rate", "linear"),
              ("outlet_J", "outlet J (flux-weighted)", "linear"),
              ("outlet_mean_T", "outlet mean T", "log"), ("max_T", "max T", "log"),
              ("dissipated_power", "dissipated power int Phi dV", "linear"))


def stop_reason(message: str) -> str:
    """The solver's named reason from a failed case's message ('' if it ran):
    ``SolverDivergedError`` texts start with ``"<reason> at iteration <k>"``."""
    if not message:
        return ""
    reason, found, _ = message.partition(" at iteration ")
    return reason if found else "error"


def thermal_study(n: int, betas=BETAS, ecs=ECS) -> xr.Dataset:
    """The beta x Ec sweep of paper-thermal at grid ``n``, with outlet_J and
    stop_reason per case (the fields of a stopped case are NaN)."""
    study = fm.sweep(fm.scene("paper-thermal", n=n), beta=list(betas), Ec=list(ecs),
                     progress=False).drop_vars("case_scene")
    with np.errstate(invalid="ignore"):               # 0 / 0 for a stopped case: NaN
        study["outlet_J"] = (("beta", "Ec"), outlet_J(study),
                             {"long_name": "flux-weighted mean J over the outlet row"})
    study["stop_reason"] = (("beta", "Ec"),
                            np.vectorize(stop_reason, otypes=[object])(study["error"].values),
                            {"long_name": "the solver's reason for stopping ('' if converged)"})
    for name, *_ in QUANTITIES:
        if name not in study:      # an attribute equal in every case stays an attribute
            ran = study["error"].values == ""
            study[name] = (("beta", "Ec"), np.where(ran, float(study.attrs.pop(name, np.nan)),
                                                    np.nan))
    return study


def figure(study: xr.Dataset, n: int):
    """One panel per quantity against Ec, one line per beta; stopped cases listed."""
    fig, axes = plt.subplots(1, len(QUANTITIES), figsize=(16, 3.4))
    for ax, (name, label, scale) in zip(axes, QUANTITIES):
        for beta in study["beta"].values:
            ax.plot(study["Ec"], study[name].sel(beta=beta), "o-", label=f"beta = {beta:g}")
        ax.set(xscale="log", yscale=scale, xlabel="Ec", ylabel=label)
    axes[0].legend()
    stopped = [f"beta={b:g}, Ec={e:g}: {study['stop_reason'].sel(beta=b, Ec=e).item()}"
               for b in study["beta"].values for e in study["Ec"].values
               if study["stop_reason"].sel(beta=b, Ec=e).item()]
    fig.suptitle(f"paper-thermal, n = {n}, Pe = {study.attrs.get('Pe', 1e3):g}"
                 + (f"; no steady state: {'; '.join(stopped)}" if stopped else ""))
    fig.tight_layout()
    return fig


def main(argv=None) -> xr.Dataset:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="n = 20")
    ap.add_argument("--out-dir", type=pathlib.Path,
                    default=pathlib.Path(__file__).parent / "output" / "thermal")
    args = ap.parse_args(argv)
    n = 20 if args.quick else 100
    study = thermal_study(n, *((QUICK_BETAS, QUICK_ECS) if args.quick else (BETAS, ECS)))
    args.out_dir.mkdir(parents=True, exist_ok=True)
    study.to_netcdf(args.out_dir / f"thermal_n{n}.nc")
    print("written", plotting.save(figure(study, n), args.out_dir / f"thermal_n{n}.png"))
    for beta in study["beta"].values:
        for Ec in study["Ec"].values:
            case = study.sel(beta=beta, Ec=Ec)
            values = " ".join(f"{name}={float(case[name]):.6g}" for name, *_ in QUANTITIES)
            reason = case["stop_reason"].item() or "converged"
            print(f"RESULT beta={beta:g} Ec={Ec:g} {values} reason={reason}")
    return study


if __name__ == "__main__":
    main()
