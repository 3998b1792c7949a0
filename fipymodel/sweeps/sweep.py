"""Parametric studies: many scenes, one Dataset with the swept parameters as dimensions.

    ds = fm.sweep(fm.scene("paper", n=50), lam=[0.05, 0.125, 0.2], alpha=[1.0, 1.575])
    ds["J"].sel(y=0.01, method="nearest").plot(col="alpha", hue="lam")

Keyword axes form a Cartesian product; ``zipped={"eta0": [...], "eta_star": [...]}``
adds one dimension (``zip_dim``, default ``"zip"``) along which the lists
advance together.  Each case's solver statistics (``converged``,
``iterations``, ``wall_time_s``, final residuals) are variables along the
sweep dimensions.  A case that fails does not abort the study: its slice is
NaN, its message is kept in ``error`` and counted in ``failed_cases``.  A
variable that only some cases have (J when ``grinding`` is swept with
``"none"``) is kept, NaN where absent.  Parameters that change the grid or
the time axis (n, the geometry, ``domain``, ``transient``, ``snapshots``, and
``t_end`` of a transient scene) cannot be swept into one Dataset; repeated
values are solved once, with a warning.  The names of the sweep dimensions
are checked before any case is solved: ``zip_dim`` must be a netCDF name (a
letter, then letters, digits or ``_``) that no field, coordinate, face
dimension, study variable or parameter of a study dataset has, and no swept
user parameter may be named like a variable of the study.

A case is keyed by its scene parameters; a Python callable in the scene (a
``viscosity`` law, ``J_field``, ``mask``) by a fingerprint of its code, its
defaults, the values its closure holds and the globals it uses (two lambdas
that differ only in a constant, or in a closure value, have different keys).
A callable whose values cannot be fingerprinted (an object that cannot be
pickled) cannot be kept in a ``store``: ``sweep`` refuses such a store before
solving, with a message; without a store its cases are keyed by identity.

Execution (:mod:`fipymodel.sweeps.execution`): ``workers=N`` runs cases on N local
processes, ``scheduler=ADDRESS`` (or a ``distributed.Client``) on a
dask.distributed cluster, which stops with a message naming the scheduler
when no worker is connected for ``dask_timeout`` seconds.  With ``store=DIR``
every finished case is written to DIR as it completes (keyed by a hash of its
scene, with a checksum, under a lock while it is solved: see
:mod:`fipymodel.sweeps.casestore`), so a rerun of an interrupted study only solves
the cases that are missing, and concurrent studies share the work.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import itertools
import logging
import math
import tempfile
import time
from dataclasses import dataclass

import numpy as np
import xarray as xr

from fipymodel.output.derived import HEADLINE
from fipymodel.output.provenance import call_history, global_attrs, without_coordinate_fill
from fipymodel.sweeps.casestore import CaseStore
from fipymodel.sweeps.fingerprint import (PROCESS_SALT, UnkeyableCallable, callable_fingerprint,
                                          callable_name)
from fipymodel.sweeps.names import STATS, check_axis, check_names
from fipymodel.sweeps.execution import ClusterError, execute
from fipymodel.scenes.files import scene_attribute
from fipymodel.scenes.parameters import PARAMETERS, ParameterError
from fipymodel.scenes.scene import Scene

__all__ = ["sweep", "plan_cases", "Case", "CaseStore", "ClusterError", "EXECUTION_ATTRS",
           "UnkeyableCallable", "callable_fingerprint"]

log = logging.getLogger("fipymodel")

#: name lists of which a study keeps the union over its cases
UNION_ATTRS = ("balances", "transported")
#: attributes that describe how and when a study ran, not what it computed
EXECUTION_ATTRS = ("study_wall_time_s", "cases_run", "cases_reused", "workers", "scheduler",
                   "history", "date_created", "cases_wall_time_s")


@dataclass(frozen=True)
class Case:
    """One point of a study: its position along the sweep dimensions and its scene."""

    index: tuple
    scene: Scene

    @property
    def key(self) -> str:
        """Stable name of the case: a hash of every scene parameter, a callable by the
        fingerprint of its code and values (:func:`callable_fingerprint`)."""
        return self._keyed[0]

    @property
    def unkeyable(self) -> str | None:
        """Why a callable of the scene has no reliable key (None if every one has)."""
        return self._keyed[1]

    @functools.cached_property
    def _keyed(self) -> tuple:
        text = repr(sorted(self.scene.parameters().items()))
        reason = None
        callables = []
        for f in dataclasses.fields(self.scene):
            value = getattr(self.scene, f.name)
            if not callable(value):
                continue
            try:
                callables.append((f.name, callable_fingerprint(value)))
            except UnkeyableCallable as exc:
                reason = reason or f"{f.name}={callable_name(value)}: {exc}"
                # unique in this process: never reused from another study's store
                callables.append((f.name, f"unkeyed:{id(value)}:{PROCESS_SALT}"))
        if callables:              # scenes without callables keep their keys
            text += repr(callables)
        return hashlib.sha1(text.encode()).hexdigest()[:16], reason


def _warn_repeats(label: str, values: list) -> None:
    repeats = [v for i, v in enumerate(values) if v in values[:i]]
    if repeats:
        log.warning("sweep %s has repeated values %s: each is solved once and appears more than "
                    "once along the dimension", label, repeats)


def plan_cases(scene: Scene, axes: dict, zipped: dict | None = None, zip_dim: str = "zip"):
    """The study's dimensions, coordinates and cases (every scene validated first)."""
    zipped = dict(zipped or {})
    for name, values in {**axes, **zipped}.items():
        check_axis(scene, name, values)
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
    check_names(scene, axes, zipped, zip_dim)
    for name, values in axes.items():
        _warn_repeats(f"axis {name!r}", list(values))
    if zipped:
        _warn_repeats(f"zipped lists {sorted(zipped)}", list(zip(*zipped.values())))
    dims = {name: list(values) for name, values in axes.items()}
    coords = {name: (name, list(values), _coordinate_attrs(name)) for name, values in axes.items()}
    per_dim = [[{name: v} for v in values] for name, values in axes.items()]
    if zipped:
        k = next(iter(lengths.values()))
        dims[zip_dim] = list(range(k))
        coords[zip_dim] = (zip_dim, np.arange(k, dtype=np.int32), {"long_name": "position in the zipped lists",
                                                   "units": "1"})
        coords.update({name: (zip_dim, list(values), _coordinate_attrs(name))
                       for name, values in zipped.items()})
        per_dim.append([{name: values[i] for name, values in zipped.items()} for i in range(k)])
    index_ranges = [range(len(values)) for values in dims.values()]
    cases = []
    for index in itertools.product(*index_ranges):
        changes = {}
        for d, i in enumerate(index):
            changes.update(per_dim[d][i])
        cases.append(Case(index, scene.replace(**changes)))
    return dims, coords, cases


def sweep(scene: Scene, *, zipped: dict | None = None, zip_dim: str = "zip", workers: int = 1,
          scheduler=None, store=None, progress: bool = True, dask_timeout: float = 60.0,
          history: str | None = None, **axes) -> xr.Dataset:
    """Solve ``scene`` for every combination of the ``axes`` values (see the module docstring).

    ``workers=1`` (the default) solves in this process; ``workers=N`` starts N
    processes, which re-import the calling script: guard it with
    ``if __name__ == "__main__":`` (``fipymodel study`` runs one per CPU).
    ``store`` (a directory) keeps finished cases so that a rerun skips them;
    without it a temporary directory is used and removed afterwards.
    ``dask_timeout``: seconds without any dask worker before the study stops
    with :class:`~fipymodel.sweeps.execution.ClusterError`.  ``history``: the
    call or command line recorded in the ``history`` attribute (default: this
    call).  ``study_wall_time_s`` is this call's time; ``cases_wall_time_s``
    the sum of the cases' solve times, kept from when each case was solved.
    """
    if not isinstance(workers, int) or isinstance(workers, bool) or workers < 1:
        raise ParameterError(f"workers={workers!r} must be an integer >= 1")
    if not isinstance(dask_timeout, (int, float)) or not (0 < dask_timeout < math.inf):
        raise ParameterError(f"dask_timeout={dask_timeout!r} must be a positive number of seconds")
    dims, coords, cases = plan_cases(scene, axes, zipped, zip_dim)
    if store is not None:
        unkeyable = next((c.unkeyable for c in cases if c.unkeyable), None)
        if unkeyable:
            raise ParameterError(
                f"store={str(store)!r} cannot keep these cases: {unkeyable}. A stored case is "
                "found again by a fingerprint of its callables' code and of every value they "
                "use, and this one has none, so another law could be mistaken for it. Use an "
                "expression law (a string), make the values it uses picklable, or run without "
                "store=")
    t0 = time.perf_counter()
    with contextlib.ExitStack() as stack:
        user_store = store is not None
        if not user_store:
            store = stack.enter_context(tempfile.TemporaryDirectory(prefix="fipymodel-study-"))
        case_store = stack.enter_context(CaseStore(store))
        results = {}
        for case in cases:
            if case.key not in results and (found := case_store.load(case)) is not None:
                results[case.key] = found
        pending = list({c.key: c for c in cases if c.key not in results}.values())
        try:
            run = _run_pending(pending, case_store, results, len(cases), progress,
                               workers=workers, scheduler=scheduler, dask_timeout=dask_timeout)
        except ClusterError as exc:
            kept = len([p for p in case_store.dir.iterdir() if p.suffix in (".nc", ".failed")])
            if user_store and kept:
                raise ClusterError(f"{exc}; {kept} finished cases are kept in {store}: rerun "
                                   "to resume") from None
            raise
        loaded = [_result(case_store, results, case) for case in cases]
    ds = _assemble(dims, coords, loaded, swept=[*axes, *(zipped or {})],
                   scenes=[scene_attribute(case.scene) for case in cases])
    swept = ", ".join(f"{k}={list(v)!r}" for k, v in axes.items())
    if zipped:
        swept += f"{', ' if swept else ''}zipped={dict(zipped)!r}"
    ds.attrs.update(global_attrs(
        f"fipymodel study of scene {scene.name} over {ds.attrs['swept']}",
        history or call_history(scene, "fipymodel.sweep", swept)))
    ds.attrs.update({"study_wall_time_s": time.perf_counter() - t0,
                     "cases_wall_time_s": float(np.nansum(ds["wall_time_s"].values))
                     if "wall_time_s" in ds else 0.0, "cases_run": run,
                     "cases_reused": len(cases) - run, "workers": workers,
                     "scheduler": str(scheduler) if scheduler is not None else "none"})
    return without_coordinate_fill(ds)


def _run_pending(pending, store: CaseStore, results: dict, total: int, progress: bool,
                 **execution) -> int:
    """Run the cases (saved as they finish); keep ``error`` messages; return how many ran here."""
    bar = None
    if progress and pending:
        from tqdm.auto import tqdm
        bar = tqdm(total=total, initial=total - len(pending), desc="study", unit="case")
    run = 0
    try:
        with contextlib.closing(execute(pending, store, **execution)) as events:
            for case, status, payload in events:
                run += status != "reused"
                if status in ("failed", "error"):
                    log.warning("case %s %s: %s", _label(case), status, payload)
                if status == "error":
                    results[case.key] = (None, payload)
                if bar is not None:
                    bar.update(1)
                    if status == "ok":
                        bar.set_postfix(last=f"{payload.attrs['wall_time_s']:.1f}s")
    finally:
        if bar is not None:
            bar.close()
    return run


def _result(store: CaseStore, results: dict, case: Case):
    """(Dataset or None, error message) of one case, read from the store once."""
    if case.key not in results:
        found = store.load(case)
        results[case.key] = found if found is not None else (
            None, "its store file is missing or damaged after solving; rerun the study")
    return results[case.key]


def _coordinate_attrs(name: str) -> dict:
    """long_name and units of a sweep coordinate (from the parameter table)."""
    parameter = PARAMETERS.get(name)
    if parameter is None:
        return {"long_name": name, "units": "1"}
    return {"long_name": parameter.doc or name, "units": parameter.unit or "1",
            "description": f"scene parameter {name}: {parameter.doc or name}"}


def _label(case: Case) -> str:
    return f"#{case.index} ({case.scene.name})"


def _same_in_all(key, present) -> bool:
    values = [ds.attrs.get(key) for ds in present]
    return all(np.array_equal(np.asarray(v), np.asarray(values[0])) for v in values)


def _numeric(value) -> bool:
    return isinstance(value, (int, float, np.number)) and not isinstance(value, (bool, np.bool_))


def _union(names_per_case) -> list:
    """Names in order of first appearance over the cases."""
    return list(dict.fromkeys(itertools.chain.from_iterable(names_per_case)))


#: variables of the grid and its faces, the same in every case (the grid cannot be
#: swept): kept once, not repeated along the sweep dimensions
GEOMETRY = ("mask", "wall_length", "wall_normal_x", "wall_normal_y")
#: the ``iterations`` of a case that failed (an int variable has no NaN)
FAILED_ITERATIONS = -1


def _stat_variable(stat: str, names: tuple, shape: tuple, loaded) -> tuple:
    """A per-case statistic along the sweep dimensions: ``converged`` a bool (False
    where a case failed), ``iterations`` an int32 (FAILED_ITERATIONS where a case
    failed), any other a float (NaN where a case failed or lacks it)."""
    long_name, units = HEADLINE.get(stat, (f"{stat} of each case (its attribute)", "1"))
    attrs = {"long_name": long_name, "units": units}
    values = [ds.attrs.get(stat) if ds is not None else None for ds, _ in loaded]
    if stat == "converged":
        array = np.array([bool(v) if v is not None else False for v in values])
        attrs = {"long_name": "whether the case converged",
                 "description": "True if the solver met its tolerance; False if not or if the "
                                "case failed (see error)"}
    elif stat == "iterations":
        array = np.array([int(v) if v is not None else FAILED_ITERATIONS for v in values],
                         dtype=np.int32)
        attrs["description"] = (f"{long_name}; {FAILED_ITERATIONS} where the case failed "
                                "(see error)")
    else:
        array = np.array([float(v) if v is not None else np.nan for v in values])
    return names, array.reshape(shape), attrs


def _assemble(dims: dict, coords: dict, loaded, swept, scenes) -> xr.Dataset:
    """Stack the cases' fields and statistics along the sweep dimensions (NaN where a case
    failed or does not have the variable); ``scenes``: each case's scene file text.

    The geometry (GEOMETRY, the grid and face coordinates) is kept once; the 0-d
    scene-parameter variables of the cases are the swept coordinates where swept,
    else kept once (the same in every case)."""
    names = tuple(dims)
    shape = tuple(len(v) for v in dims.values())
    present = [ds for ds, _ in loaded if ds is not None]
    data = {}
    scalars = {str(v) for ds in present for v in ds.data_vars if ds[v].ndim == 0}
    for var in _union(ds.data_vars for ds in present):
        if var in GEOMETRY or var in scalars:
            continue
        example = next(ds[var] for ds in present if var in ds.data_vars)
        blank = np.full(example.shape, np.nan)
        stack = np.stack([ds[var].values if ds is not None and var in ds.data_vars else blank
                          for ds, _ in loaded])
        data[var] = ((*names, *example.dims), stack.reshape(shape + example.shape), example.attrs)
    keys = _union(ds.attrs for ds in present)
    varying = [k for k in keys if k not in coords and k not in STATS and not _same_in_all(k, present)
               and _numeric(next(ds.attrs[k] for ds in present if k in ds.attrs))]
    for stat in [s for s in STATS if s in keys] + varying:
        data[stat] = _stat_variable(stat, names, shape, loaded)
    data["error"] = (names, np.array([msg or "" for _, msg in loaded], dtype=object).reshape(shape),
                     {"long_name": "error message of a failed case",
                      "description": "error message of a failed case ('' if it ran)"})
    data["case_scene"] = (names, np.array([case_scene for case_scene in scenes],
                                          dtype=object).reshape(shape),
                          {"long_name": "the scene file of each case",
                           "description": "the scene file of each case "
                                          "(scene_from_toml(text=...) re-runs it)"})
    template = present[0] if present else xr.Dataset()
    held = {str(n) for d in present for n in (*d.variables, *d.dims) if str(n) not in scalars}
    clash = sorted((set(coords) | set(names)) & held)
    if clash:                    # a name check_names does not know (a new field?)
        raise ParameterError(f"the study's dimension or coordinate {clash[0]!r} is also a "
                             "variable or dimension of its cases; rerun with another name (with a "
                             "store, the solved cases are kept and reused)")
    ds = xr.Dataset(data, coords={**coords, **{c: template[c] for c in template.coords}})
    for var in [*GEOMETRY, *sorted(scalars)]:
        if var in ds.variables or var in swept or var not in template.data_vars:
            continue
        values = [d[var].values if d is not None and var in d.data_vars else None
                  for d, _ in loaded]
        if var in GEOMETRY or all(np.array_equal(v, template[var].values)
                                  for v in values if v is not None):
            ds[var] = template[var]
        else:                        # differs between the cases although not swept
            numeric = template[var].dtype.kind in "biuf"
            fill = np.nan if numeric else ""
            ds[var] = (names, np.array([fill if v is None else v.item() for v in values],
                                       dtype=float if numeric else object).reshape(shape),
                       template[var].attrs)
    attrs = {k: v for k, v in template.attrs.items()
             if k not in swept and k not in STATS and k not in varying
             and all(k in d.attrs for d in present) and _same_in_all(k, present)}
    for key in UNION_ATTRS:          # a swept kappa = 0 leaves omega out of some cases
        names = _union([n.strip() for n in str(d.attrs.get(key, "")).split(",") if n.strip()]
                       for d in present)
        if names:
            attrs[key] = ", ".join(names)
    attrs.update({"swept": ", ".join(swept), "cases": len(loaded),
                  "failed_cases": sum(bool(msg) for _, msg in loaded)})
    ds.attrs = attrs
    return ds
