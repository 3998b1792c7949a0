"""Command line: solve scenes and studies, list and describe them, plot, animate and export results.

    fipymodel run [SCENE | FILE.toml] [--n N] [--set NAME=VALUE ...] [--out FILE.nc [--resume]]
                  [--save-scene FILE.toml]   (default --out: SCENE_nN.nc here, never overwritten;
                  a transient's file is rewritten after every snapshot)
    fipymodel study SPEC.toml [--out study.nc] [--workers N] [--scheduler ADDRESS] [--store DIR]
                    [--dask-timeout SECONDS]   (exit 3 if any case failed)
    fipymodel scenes
    fipymodel parameters
    fipymodel describe [SCENE] [--set NAME=VALUE ...]
    fipymodel plot FILE.nc [--field NAME] [--out FILE.png] [--streamlines] [--sel NAME=VALUE ...]
                   [--time T] [--cmap NAME]
    fipymodel animate FILE.nc [--field NAME] [--out FILE.gif] [--sel NAME=VALUE ...] [--cmap NAME]
                      [--fps N]
    fipymodel export FILE.nc --vtk OUT.vtu [--sel NAME=VALUE ...] [--time T]
    fipymodel scene RESULT.nc [--out FILE.toml]   (the scene file that re-runs a result)
    fipymodel --version

A study's result (swept dimensions) is drawn or exported one case at a time: plot, animate
and export refuse it without a --sel for every swept dimension.  plot's and animate's
default image (FILE.png, FILE.gif beside FILE.nc) is never replaced: FILE-1.png, ... is
taken instead, as run does with its default SCENE_nN.nc; an explicit --out is replaced,
as run replaces its explicit --out, and the output says so.
"""

from __future__ import annotations

import contextlib
import errno
import gc
import logging
import os
import re
import shlex
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from fipymodel.solvers.convergence import SolverDivergedError
from fipymodel.sweeps.execution import ClusterError
from fipymodel.geometry.shapes import GeometryError, ScalingWarning
from fipymodel.geometry.gridcheck import InexactGridWarning, ResolutionWarning
from fipymodel.parameter import parameter_table
from fipymodel.scenes.parameters import PARAMETERS, ParameterError
from fipymodel.cli_arguments import build_parser, check_paths
from fipymodel.cli_settings import scene_from_args, selection
from fipymodel.scenes.scene import SCENES, UnusedParameterWarning
from fipymodel.output.provenance import command_line
from fipymodel.output.summary import summary
from fipymodel.output.storage import OutputError, check_output_path, write_netcdf, write_text
from fipymodel.scenes.files import study_from_toml

__all__ = ["main"]

#: when this module was imported (the command's start where /proc is missing)
_STARTED = time.perf_counter()


def _default_out(sc) -> Path:
    """``SCENE_nN.nc`` in the current folder (the scene name made file-safe, never hidden:
    no leading dot)."""
    safe = re.sub(r'[^A-Za-z0-9_.+-]', '_', sc.name).lstrip("._")
    return Path(f"{safe or 'scene'}_n{sc.n}.nc")


def _cmd_run(args) -> int:
    from fipymodel.output.checkpoint import ResultFile, refuse_partial, resumable_result
    from fipymodel.runner import solve
    sc = scene_from_args(args)
    check_output_path(args.out or _default_out(sc))       # before solving, not after
    if args.out and not args.resume:      # a complete --out is replaced, a partial one kept
        refuse_partial(args.out)
    if args.resume:
        if not args.out:
            raise ParameterError("--resume needs --out FILE.nc: the partial result to continue")
        done = resumable_result(args.out, sc).attrs
        if done.get("complete", 1):
            print(f"{args.out} is complete ({done.get('snapshots_done', '?')} snapshots, "
                  f"t = {done['t_end']:g}): nothing to resume")
            return 0
    if args.save_scene:
        from fipymodel.scenes.files import scene_to_toml
        check_output_path(args.save_scene, "--save-scene", example="scene.toml")
        write_text(scene_to_toml(sc), args.save_scene)
    # atomic writes, a transient's after every snapshot: the previous file or the new one
    target = ResultFile(args.out or _default_out(sc), new=not args.out)
    try:
        ds = solve(sc, progress=not args.quiet, history=command_line(), out=target,
                   resume=args.resume)
    except KeyboardInterrupt:
        raise KeyboardInterrupt(_what_was_kept(sc, target, args.argv)) from None
    out, note = target.path, ""
    if not args.out and out != _default_out(sc):
        note = f" ({_default_out(sc)} exists and is kept; --out FILE.nc names the file)"
    print(summary(ds, elapsed=_process_age()))
    print(f"  written     {out}{note}")
    return 0


def _what_was_kept(sc, target, argv) -> str:
    """What an interrupted run leaves, and the command that resumes a partial transient."""
    path = Path(target.path)
    if not sc.transient:
        return "nothing was written (a steady solve keeps no partial result); run it again"
    if not path.is_file():
        return (f"no snapshot was reached, so {path} was not written; run it again")
    words, skip = [], False
    for word in argv:
        if skip or word == "--resume":
            skip = False
            continue
        if word == "--out":
            skip = True
            continue
        if not word.startswith("--out="):
            words.append(word)
    resume = shlex.join(["fipymodel", *words, "--out", str(path), "--resume"])
    return (f"{path} keeps the snapshots done so far (complete = 0); continue with: {resume}")


def _process_age() -> float:
    """Seconds since this process started (interpreter and imports included), from
    /proc where there is one, else since the command began."""
    try:
        ticks = int(Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()[19])
        return time.clock_gettime(time.CLOCK_BOOTTIME) - ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, AttributeError):
        return time.perf_counter() - _STARTED


def _cmd_study(args) -> int:
    """SPEC.toml: a [scene] table (a scene file), [sweep] product axes, [zip] lists.

    Exit 0 when every case converged, 3 when any failed (after writing OUT).
    """
    from fipymodel.sweeps.sweep import sweep
    base, axes, zipped, zip_dim = study_from_toml(args.spec)
    check_output_path(args.out)
    store = args.store or f"{args.out}.cases"
    out_path, store_path = (os.path.realpath(p) for p in (args.out, store))
    if os.path.commonpath([out_path, store_path]) in (out_path, store_path):
        raise ParameterError(f"--store {store} and --out {args.out} are "
                             + ("the same path" if out_path == store_path else
                                "one inside the other")
                             + ": the store is a directory of case files and the output one "
                               f"netCDF file; give another store (default: {args.out}.cases)")
    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    ds = sweep(base, zipped=zipped, zip_dim=zip_dim, workers=workers, scheduler=args.scheduler,
               store=store, progress=not args.quiet, dask_timeout=args.dask_timeout,
               history=command_line(), **axes)
    write_netcdf(ds, args.out)
    failed = ds.attrs["failed_cases"]
    print(f"{ds.attrs['cases']} cases ({failed} failed, "
          f"{ds.attrs['cases_reused']} reused from {store}) over {ds.attrs['swept']} in "
          f"{ds.attrs['study_wall_time_s']:.1f} s (cases' own solve times "
          f"{ds.attrs['cases_wall_time_s']:.1f} s); written {args.out}")
    if not failed:
        return 0
    errors = ds["error"]
    for index, message in [(i, m) for i, m in np.ndenumerate(errors.values) if m][:5]:
        where = ", ".join(f"{d}={errors[d].values[i]}" for d, i in zip(errors.dims, index))
        print(f"  failed: {where}: {message.splitlines()[0][:200]}", file=sys.stderr)
    print(f"fipymodel: {failed} of {ds.attrs['cases']} cases failed (NaN in {args.out}, "
          "messages in its variable 'error')", file=sys.stderr)
    return 3


def _cmd_scenes(args) -> int:
    width = max(len(n) for n in SCENES)
    for name, sc in SCENES.items():
        print(f"{name:<{width}}  {sc.description}")
    return 0


def _cmd_parameters(args) -> int:
    """The parameter table (fipymodel.scenes.parameters.PARAMETERS), one line each, then
    the SI inputs of a scene file's [dimensional] table (DIMENSIONAL_INPUTS)."""
    from fipymodel.scenes.dimensional import DIMENSIONAL_INPUTS
    print(parameter_table(PARAMETERS.values()))
    print()
    print("[dimensional] inputs of a scene file (SI; all nine together replace H, L, L0, H1, "
          "g, alpha, eta0, eta_star):")
    width = max(map(len, DIMENSIONAL_INPUTS))
    unit_width = max(len(unit) for unit, _ in DIMENSIONAL_INPUTS.values())
    for name, (unit, meaning) in DIMENSIONAL_INPUTS.items():
        print(f"  {name:<{width}}  {unit:<{unit_width}}  {meaning}")
    return 0


def _cmd_describe(args) -> int:
    from fipymodel.model import Model
    sc = scene_from_args(args)
    model = Model(sc)
    d = model.describe()
    print(f"scene {sc.name}: {sc.description}")
    print("geometry: axisymmetric, the half section 0 <= r <= L (x is the radius; areas and "
          "volumes weighted by r, per radian: flows and forces in results are for the full "
          "turn)" if model.grid.axisymmetric else "geometry: plane (flows and forces per "
          "length of depth)")
    grid = model.grid.representation_attrs()
    print(f"grid n={sc.n}: {model.grid.number_of_cells} cells, outlet "
          f"{grid['outlet_width_represented']:.4g} wide on the grid (2*L0={2 * sc.L0:g}); "
          f"{'represents the shape' if grid['grid_note'] == 'none' else grid['grid_note']}")
    for eq, terms in d["equations"].items():
        print(f"{eq}:")
        for t in terms:
            print(f"  + {t}")
    print("boundary conditions:")
    for b in d["boundary conditions"]:
        print(f"  - {b}")
    print("left out:")
    for t in d["left out"]:
        print(f"  - {t}")
    if sc.dimensional:
        from fipymodel.output.dataset import scale_attrs
        print("scales (SI, from the [dimensional] inputs; fm.to_si converts a result):")
        for attr, value in scale_attrs(sc).items():
            print(f"  {attr} = {value:.6g}")
    else:
        print("scales: none (a non-dimensional scene; give a [dimensional] table for SI units)")
    return 0


def _kept_note(out, default) -> str:
    """What ``written OUT`` adds when a free name was taken because ``default`` exists
    (as run's summary says it)."""
    if Path(out) != Path(default):
        return f" ({default} exists and is kept; --out names the file)"
    return ""


def _cmd_plot(args) -> int:
    """FILE.nc -> a PNG map of one field (default: the last snapshot; a study needs --sel)."""
    import matplotlib
    matplotlib.use("Agg")
    from fipymodel.output.plotting import plot_file
    given = Path(args.out) if args.out else None
    if given:                              # a missing folder is refused, as by run and export
        check_output_path(args.out, "--out", example="map.png")
    replaces = " (replaced the existing file)" if given and given.is_file() else ""
    out = plot_file(args.file, field=args.field, out=args.out, streamlines=args.streamlines,
                    sel=selection(args.sel), time=args.time, cmap=args.cmap)
    print(f"written {out}"
          + (replaces if given else _kept_note(out, Path(args.file).with_suffix(".png"))))
    return 0


def _cmd_animate(args) -> int:
    """FILE.nc (a transient) -> a GIF, one frame per snapshot (a study needs --sel)."""
    import matplotlib
    matplotlib.use("Agg")
    from fipymodel.output.animation import animate
    from fipymodel.output.plotting import new_file
    from fipymodel.output.selection import read_result, select_case
    given = Path(args.out) if args.out else None
    default = Path(args.file).with_suffix(".gif")
    replaces = " (replaced the existing file)" if given and given.is_file() else ""
    ds = select_case(read_result(args.file), selection(args.sel))   # before a name is taken

    def write(path):
        return animate(ds, args.field, path, cmap=args.cmap, fps=args.fps)

    out = write(given) if given else new_file(default, write)
    print(f"written {out} ({ds.sizes.get('time', 1)} frames)"
          + (replaces if given else _kept_note(out, default))
          + f", {args.fps:g} frames per second")
    return 0


def _cmd_scene(args) -> int:
    """RESULT.nc -> the scene file that re-runs it (its attribute 'scene'), printed or
    written to --out FILE.toml (replaced if it exists, and said so)."""
    from fipymodel.output.selection import read_result
    from fipymodel.scenes.files import SCENE_ATTR, scene_from_attrs, scene_to_toml
    attrs = read_result(args.file).attrs          # refuses what is not a fipymodel result
    if SCENE_ATTR not in attrs and "fipymodel_version" not in attrs:
        raise ParameterError(f"{args.file!r} is not a fipymodel result: it has no attribute "
                             f"{SCENE_ATTR!r} (the scene file of fipymodel run, study or "
                             "fm.solve)")
    text = scene_to_toml(scene_from_attrs(attrs))  # checked: it reads back as a scene
    if not args.out:
        sys.stdout.write(text)
        return 0
    given = Path(args.out)
    check_output_path(given, "--out", example="scene.toml")
    replaces = " (replaced the existing file)" if given.is_file() else ""
    write_text(text, given)
    print(f"written {given}{replaces}: fipymodel run {shlex.quote(str(given))} re-runs "
          f"{args.file}")
    return 0


def _cmd_export(args) -> int:
    """FILE.nc -> VTK files for ParaView (a .vtu, or a series and its .pvd)."""
    from fipymodel.output.selection import read_result
    from fipymodel.output.vtk import to_vtk
    ds = read_result(args.file)
    out = to_vtk(ds, args.vtk, sel=selection(args.sel), time=args.time)
    print(f"written {out}" + (f" (a collection of {ds.sizes['time']} .vtu files beside it)"
                              if out.suffix == ".pvd" else ""))
    return 0


def _run_showing_grid_warnings(args) -> int:
    """Run the command ``args.command``; an InexactGridWarning, ScalingWarning or
    UnusedParameterWarning shows as one line."""
    with warnings.catch_warnings():
        default = warnings.showwarning

        def show(message, category, *rest, **kwargs):
            if issubclass(category, (InexactGridWarning, ResolutionWarning, ScalingWarning,
                                      UnusedParameterWarning)):
                print(f"fipymodel: warning: {message}", file=sys.stderr)
            else:
                default(message, category, *rest, **kwargs)

        warnings.showwarning = show
        return COMMANDS[args.command](args)


#: what each command runs
COMMANDS = {"run": _cmd_run, "study": _cmd_study, "scenes": _cmd_scenes,
            "parameters": _cmd_parameters, "describe": _cmd_describe, "plot": _cmd_plot,
            "animate": _cmd_animate, "export": _cmd_export, "scene": _cmd_scene}


#: optional modules that ``fipymodel run`` never uses but that its libraries import when
#: they are installed: dask (xarray's duck-array check of every new Variable imports
#: ``dask.array``, and ``to_netcdf`` asks dask for its scheduler, importing
#: ``dask.distributed``): about 0.7 s of every run; matplotlib (FiPy's viewers, imported
#: with FiPy where matplotlib can be imported, else left out): about 0.1 s
NOT_USED_BY_RUN = ("dask", "matplotlib")


def _own_process_run() -> None:
    """In the process of one ``fipymodel run`` (the console script or ``python -m
    fipymodel.cli``, never a caller of ``main(argv)``), importing a module of
    NOT_USED_BY_RUN fails as if it were not installed, unless it is imported already.
    A run makes numpy arrays only, which xarray then takes as such, and draws nothing;
    the process ends with the command, so nothing else in it wants dask or matplotlib."""
    for name in NOT_USED_BY_RUN:
        if name not in sys.modules:
            sys.modules[name] = None          # import name -> ModuleNotFoundError


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    own_process = argv is None and getattr(args, "command", None) == "run"
    if own_process:
        _own_process_run()
    try:
        return _main(args)
    finally:
        if own_process:
            # the process ends now: the objects of the run (FiPy's variables, the
            # model, the Dataset) need no cyclic collection at exit, which would take
            # about 0.5 s (atexit handlers, flushes and reference counting still run)
            gc.freeze()


def _main(args) -> int:
    logging.basicConfig(level=logging.INFO if getattr(args, "verbose", False) else logging.WARNING,
                        format="%(message)s")
    try:
        check_paths(args)                    # outputs onto inputs, wrong extensions
        code = _run_showing_grid_warnings(args)
        sys.stdout.flush()                   # a full stdout (> /dev/full) fails here, not at exit
        return code
    except (ParameterError, GeometryError) as exc:
        print(f"fipymodel: error: {'; '.join(str(exc).splitlines())}", file=sys.stderr)
        return 2
    except MemoryError:
        print("fipymodel: error: out of memory (more than fipymodel.geometry.memory estimated for this "
              "scene); use a smaller n", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        print("fipymodel: interrupted" + (f": {exc}" if str(exc) else ""), file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader of our output went away (``| head``): quiet, as the Python docs advise
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except SolverDivergedError as exc:
        print(f"fipymodel: solver stopped: {exc}", file=sys.stderr)
        return 3
    except (OutputError, ClusterError) as exc:
        print(f"fipymodel: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        if not _stdout_failed(exc):
            raise
        print(f"fipymodel: error: cannot write to standard output: {exc.strerror or exc}",
              file=sys.stderr)
        return 1


def _stdout_failed(exc: OSError) -> bool:
    """Whether ``exc`` is standard output failing (``> /dev/full``): flushing it fails, or
    ``exc`` is a full device or an I/O error that names no file (fipymodel's own writes
    name theirs).  If so, stdout is pointed at os.devnull, so that the interpreter's last
    flush at exit does not fail again."""
    try:
        sys.stdout.flush()
        unnamed = (exc.filename is None and exc.errno in (errno.ENOSPC, errno.EIO, errno.EFBIG,
                                                           getattr(errno, "EDQUOT", -1)))
        if not unnamed:
            return False
    except OSError:
        pass
    with contextlib.suppress(OSError, ValueError):
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return True


if __name__ == "__main__":
    sys.exit(main())
