"""Parametric studies: many scenes, one Dataset with the swept parameters as dimensions.

    ds = fm.sweep(fm.scene("paper", n=50), lam=[0.05, 0.125, 0.2], alpha=[1.0, 1.575])
    ds["J"].sel(y=0.01, method="nearest").plot(col="alpha", hue="lam")

Keyword axes form a Cartesian product; ``zipped={"eta0": [...], "eta_star": [...]}``
adds one dimension (``zip_dim``, default ``"zip"``) along which the lists
advance together.  Each case's solver statistics (``converged``,
``iterations``, ``wall_time_s``, final residuals) are variables along the
sweep dimensions.  A case that fails does not abort the study: its slice is
NaN and its message is kept in ``error``.  Parameters that change the grid
(n and the geometry) cannot be swept into one Dataset.

Execution: ``workers=N`` runs cases on N local processes, ``scheduler=ADDRESS``
(or a ``distributed.Client``) on a dask.distributed cluster.  With
``store=DIR`` every finished case is written to DIR as it completes (keyed by
a hash of its scene), so a rerun of an interrupted study only solves the
cases that are missing.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import hashlib
import itertools
import logging
import multiprocessing
import os
import pathlib
import tempfile
import time
from dataclasses import dataclass

import numpy as np
import xarray as xr

from .convergence import SolverDivergedError
from .parameters import ParameterError
from .scene import Scene
from .solve import solve

__all__ = ["sweep", "plan_cases", "Case", "CaseStore", "EXECUTION_ATTRS"]

log = logging.getLogger("fipymodel")

GRID_PARAMETERS = ("n", "H", "L", "L0", "H1", "mask", "transient")
STATS = ("converged", "iterations", "wall_time_s", "residual_momentum", "residual_continuity",
         "residual_microinertia", "outflow_rate", "max_p", "min_J", "max_J")
#: attributes that describe how a study ran, not what it computed
EXECUTION_ATTRS = ("study_wall_time_s", "cases_run", "cases_reused", "workers", "scheduler")


@dataclass(frozen=True)
class Case:
    """One point of a study: its position along the sweep dimensions and its scene."""

    index: tuple
    scene: Scene

    @property
    def key(self) -> str:
        """Stable name of the case: a hash of every scene parameter."""
        text = repr(sorted(self.scene.parameters().items()))
        return hashlib.sha1(text.encode()).hexdigest()[:16]


def plan_cases(scene: Scene, axes: dict, zipped: dict | None = None, zip_dim: str = "zip"):
    """The study's dimensions, coordinates and cases (every scene validated first)."""
    zipped = dict(zipped or {})
    for name, values in {**axes, **zipped}.items():
        if name in GRID_PARAMETERS:
            raise ParameterError(f"cannot sweep {name!r}: it changes the grid or the time axis, so "
                                 "the cases do not share dimensions; run separate sweeps")
        if isinstance(values, (str, bytes)) or not hasattr(values, "__len__"):
            raise ParameterError(f"sweep axis {name}={values!r} must be a list of values")
        if len(values) == 0:
            raise ParameterError(f"axis {name!r} has no values")
    both = set(axes) & set(zipped)
    if both:
        raise ParameterError(f"{sorted(both)[0]!r} is both a product axis and a zipped list")
    if not axes and not zipped:
        raise ParameterError("sweep needs at least one parameter axis, e.g. lam=[0.1, 0.2]")
    lengths = {name: len(v) for name, v in zipped.items()}
    if len(set(lengths.values())) > 1:
        raise ParameterError(f"zipped lists must have the same length; got {lengths}")
    if zip_dim in axes:
        raise ParameterError(f"zip_dim={zip_dim!r} is also a product axis; choose another name")
    dims = {name: list(values) for name, values in axes.items()}
    coords = {name: (name, list(values)) for name, values in axes.items()}
    per_dim = [[{name: v} for v in values] for name, values in axes.items()]
    if zipped:
        k = next(iter(lengths.values()))
        dims[zip_dim] = list(range(k))
        coords[zip_dim] = (zip_dim, np.arange(k))
        coords.update({name: (zip_dim, list(values)) for name, values in zipped.items()})
        per_dim.append([{name: values[i] for name, values in zipped.items()} for i in range(k)])
    index_ranges = [range(len(values)) for values in dims.values()]
    cases = []
    for index in itertools.product(*index_ranges):
        changes = {}
        for d, i in enumerate(index):
            changes.update(per_dim[d][i])
        cases.append(Case(index, scene.replace(**changes)))
    return dims, coords, cases


def run_case(scene: Scene):
    """Solve one case: ``("ok", Dataset)``, ``("failed", message)`` or ``("error", message)``.

    ``failed`` is a solver verdict (deterministic, kept in the store);
    ``error`` is anything else (retried on a rerun).  Runs inside workers.
    """
    try:
        return "ok", solve(scene)
    except SolverDivergedError as exc:
        return "failed", str(exc)
    except Exception as exc:  # noqa: BLE001 - a study must survive any one case
        return "error", f"{type(exc).__name__}: {exc}"


class CaseStore:
    """A directory holding one netCDF file per finished case (``KEY.nc``) or its
    failure message (``KEY.failed``).  Files are written atomically."""

    def __init__(self, directory):
        self.dir = pathlib.Path(directory)
        self.dir.mkdir(parents=True, exist_ok=True)

    def finished(self, case: Case) -> bool:
        return (self.dir / f"{case.key}.nc").exists() or (self.dir / f"{case.key}.failed").exists()

    def save(self, case: Case, status: str, payload) -> None:
        if status == "ok":
            target = self.dir / f"{case.key}.nc"
            tmp = target.with_suffix(".nc.part")
            payload.to_netcdf(tmp)
        elif status == "failed":
            target = self.dir / f"{case.key}.failed"
            tmp = target.with_suffix(".failed.part")
            tmp.write_text(payload)
        else:
            return
        os.replace(tmp, target)

    def load(self, case: Case):
        """(Dataset or None, error message)."""
        failed = self.dir / f"{case.key}.failed"
        if failed.exists():
            return None, failed.read_text()
        return xr.load_dataset(self.dir / f"{case.key}.nc"), ""


@contextlib.contextmanager
def _threads_per_process(count: int):
    """Limit BLAS/MKL threads in worker processes started inside the block."""
    names = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")
    saved = {k: os.environ.get(k) for k in names}
    os.environ.update({k: str(count) for k in names})
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _completed(cases, workers: int, scheduler):
    """Yield ``(case, (status, payload))`` as cases finish, in any order."""
    if scheduler is not None:
        yield from _completed_dask(cases, scheduler)
        return
    if workers <= 1 or len(cases) <= 1:
        for case in cases:
            yield case, run_case(case.scene)
        return
    workers = min(workers, len(cases))
    threads = max(1, (os.cpu_count() or 1) // workers)
    with _threads_per_process(threads), concurrent.futures.ProcessPoolExecutor(
            max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = {pool.submit(run_case, case.scene): case for case in cases}
        try:
            for fut in concurrent.futures.as_completed(futures):
                yield futures[fut], fut.result()
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise


def _completed_dask(cases, scheduler):
    try:
        import distributed
    except ImportError:
        raise ParameterError("scheduler=... needs dask.distributed: "
                             "pip install 'fipymodel[dask]'") from None
    own = not isinstance(scheduler, distributed.Client)
    client = distributed.Client(scheduler) if own else scheduler
    try:
        futures = {client.submit(run_case, case.scene, pure=False): case for case in cases}
        for fut in distributed.as_completed(list(futures)):
            yield futures[fut], fut.result()
    finally:
        if own:
            client.close()


def sweep(scene: Scene, *, zipped: dict | None = None, zip_dim: str = "zip", workers: int = 1,
          scheduler=None, store=None, progress: bool = True, **axes) -> xr.Dataset:
    """Solve ``scene`` for every combination of the ``axes`` values (see the module docstring).

    ``workers=1`` (the default) solves in this process; ``workers=N`` starts N
    processes, which re-import the calling script: guard it with
    ``if __name__ == "__main__":`` (``fipymodel study`` runs one per CPU).
    ``store`` (a directory) keeps finished cases so that a rerun skips them;
    without it a temporary directory is used and removed afterwards.
    """
    if not isinstance(workers, int) or workers < 1:
        raise ParameterError(f"workers={workers!r} must be an integer >= 1")
    dims, coords, cases = plan_cases(scene, axes, zipped, zip_dim)
    t0 = time.perf_counter()
    with contextlib.ExitStack() as stack:
        if store is None:
            store = stack.enter_context(tempfile.TemporaryDirectory(prefix="fipymodel-study-"))
        cases_store = CaseStore(store)
        pending = [c for c in cases if not cases_store.finished(c)]
        errors = _run_pending(pending, cases_store, workers, scheduler, progress, len(cases))
        loaded = [cases_store.load(c) if c.key not in errors else (None, errors[c.key])
                  for c in cases]
    ds = _assemble(dims, coords, cases, loaded, swept=[*axes, *(zipped or {})])
    ds.attrs.update({"study_wall_time_s": time.perf_counter() - t0, "cases_run": len(pending),
                     "cases_reused": len(cases) - len(pending), "workers": workers,
                     "scheduler": str(scheduler) if scheduler is not None else "none"})
    return ds


def _run_pending(pending, store: CaseStore, workers, scheduler, progress, total) -> dict:
    """Run the cases, save each as it finishes; return {key: message} of non-solver errors."""
    bar = None
    if progress and pending:
        from tqdm.auto import tqdm
        bar = tqdm(total=total, initial=total - len(pending), desc="study", unit="case")
    errors = {}
    try:
        for case, (status, payload) in _completed(pending, workers, scheduler):
            store.save(case, status, payload)
            if status != "ok":
                log.warning("case %s %s: %s", _label(case), status, payload)
            if status == "error":
                errors[case.key] = payload
            if bar is not None:
                bar.update(1)
                if status == "ok":
                    bar.set_postfix(last=f"{payload.attrs['wall_time_s']:.1f}s")
    finally:
        if bar is not None:
            bar.close()
    return errors


def _label(case: Case) -> str:
    return f"#{case.index} ({case.scene.name})"


def _same_in_all(key, loaded) -> bool:
    values = [ds.attrs.get(key) for ds, _ in loaded if ds is not None]
    return all(np.array_equal(np.asarray(v), np.asarray(values[0])) for v in values)


def _varying_attrs(template, results) -> list:
    """Scalar numeric attributes that differ between cases (they become variables)."""
    out = []
    for key, value in template.attrs.items():
        if isinstance(value, (int, float, np.number)) and not isinstance(value, bool) \
                and not _same_in_all(key, [(ds, "") for ds in results]):
            out.append(key)
    return out


def _assemble(dims: dict, coords: dict, cases, loaded, swept) -> xr.Dataset:
    """Stack the cases' fields and statistics along the sweep dimensions."""
    names = tuple(dims)
    shape = tuple(len(v) for v in dims.values())
    template = next((ds for ds, _ in loaded if ds is not None), None)
    if template is None:
        raise SolverDivergedError("diverged-all-cases", 0, {}, "check the swept ranges",
                                  loaded[0][1])
    data = {}
    for var in template.data_vars:
        if var == "mask":
            continue
        blank = np.full(template[var].shape, np.nan)
        stack = np.stack([ds[var].values if ds is not None else blank for ds, _ in loaded])
        data[var] = ((*names, *template[var].dims), stack.reshape(shape + template[var].shape),
                     template[var].attrs)
    varying = [k for k in _varying_attrs(template, [ds for ds, _ in loaded if ds is not None])
               if k not in coords and k not in STATS]
    for stat in [s for s in STATS if s in template.attrs] + varying:
        vals = [float(ds.attrs[stat]) if ds is not None and stat in ds.attrs else np.nan
                for ds, _ in loaded]
        data[stat] = (names, np.array(vals).reshape(shape))
    data["error"] = (names, np.array([msg for _, msg in loaded], dtype=object).reshape(shape),
                     {"long_name": "error message of a failed case ('' if it ran)"})
    ds = xr.Dataset(data, coords={**coords, **{c: template[c] for c in template.coords}})
    ds["mask"] = template["mask"]
    attrs = {k: v for k, v in template.attrs.items()
             if k not in swept and k not in STATS and k not in varying and _same_in_all(k, loaded)}
    attrs.update({"swept": ", ".join(swept), "cases": len(cases),
                  "failed_cases": sum(bool(msg) for _, msg in loaded)})
    ds.attrs = attrs
    return ds
