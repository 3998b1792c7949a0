"""Parametric studies: many scenes, one Dataset with the swept parameters as dimensions.

    ds = fm.sweep(fm.scene("paper", n=50), lam=[0.05, 0.125, 0.2], alpha=[1.0, 1.575])
    ds["J"].sel(y=0.01, method="nearest").plot(col="alpha", hue="lam")

Cartesian product over the keyword axes.  Each case's solver statistics
(``converged``, ``iterations``, ``wall_time_s``, final residuals) are variables
along the sweep dimensions; a case that fails does not abort the study: its
slice is NaN and its error message is kept in ``error``.  Parameters that
change the grid (n and the geometry) cannot be swept into one Dataset.
"""

from __future__ import annotations

import itertools
import logging
import time

import numpy as np
import xarray as xr

from .convergence import SolverDivergedError
from .parameters import ParameterError
from .scene import Scene
from .solve import solve

__all__ = ["sweep"]

log = logging.getLogger("fipymodel")

GRID_PARAMETERS = ("n", "H", "L", "L0", "H1", "mask", "transient")
STATS = ("converged", "iterations", "wall_time_s", "residual_momentum", "residual_continuity",
         "residual_microinertia", "outflow_rate", "max_p", "min_J", "max_J")


def sweep(scene: Scene, *, progress: bool = True, **axes) -> xr.Dataset:
    """Solve ``scene`` for every combination of the ``axes`` values."""
    if not axes:
        raise ParameterError("sweep needs at least one parameter axis, e.g. lam=[0.1, 0.2]")
    for name, values in axes.items():
        if name in GRID_PARAMETERS:
            raise ParameterError(f"cannot sweep {name!r}: it changes the grid or the time axis, so "
                             "the cases do not share dimensions; run separate sweeps")
        if len(values) == 0:
            raise ParameterError(f"axis {name!r} has no values")
    names = list(axes)
    combos = list(itertools.product(*(list(v) for v in axes.values())))
    scenes = [scene.replace(**dict(zip(names, combo))) for combo in combos]   # validates all first
    bar = None
    if progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=len(scenes), desc="sweep", unit="case")
    results, errors = [], []
    t0 = time.perf_counter()
    for sc in scenes:
        try:
            results.append(solve(sc))
            errors.append("")
        except SolverDivergedError as exc:
            log.warning("case %s failed: %s", {k: getattr(sc, k) for k in names}, exc)
            results.append(None)
            errors.append(str(exc))
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    template = next((r for r in results if r is not None), None)
    if template is None:
        raise SolverDivergedError("diverged-all-cases", 0, {}, "check the swept ranges",
                                  errors[0])
    shape = tuple(len(v) for v in axes.values())
    coords = {name: list(values) for name, values in axes.items()}
    data = {}
    for var in template.data_vars:
        if var == "mask":
            continue
        stack = np.stack([(r[var].values if r is not None else np.full(template[var].shape, np.nan))
                          for r in results])
        data[var] = ((*names, *template[var].dims), stack.reshape(shape + template[var].shape),
                     template[var].attrs)
    for stat in STATS:
        if stat in template.attrs:
            vals = [float(r.attrs[stat]) if r is not None and stat in r.attrs else np.nan
                    for r in results]
            data[stat] = (tuple(names), np.array(vals).reshape(shape))
    data["error"] = (tuple(names), np.array(errors, dtype=object).reshape(shape),
                     {"long_name": "error message of a failed case ('' if it ran)"})
    ds = xr.Dataset(data, coords={**coords, **{c: template[c] for c in template.coords}})
    ds["mask"] = template["mask"]
    attrs = {k: v for k, v in template.attrs.items() if k not in names and k not in STATS}
    attrs.update({"swept": ", ".join(names), "cases": len(scenes),
                  "failed_cases": sum(bool(e) for e in errors),
                  "study_wall_time_s": time.perf_counter() - t0})
    ds.attrs = attrs
    return ds
