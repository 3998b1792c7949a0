"""The command line's arguments: one sub-parser per command (``cli.py`` runs them),
and :func:`check_paths`, the rules every command's file arguments follow."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from fipymodel.scenes.parameters import PARAMETERS, ParameterError
from fipymodel.scenes.scene import SCENES

__all__ = ["DESCRIPTION", "build_parser", "check_paths", "version_text"]

DESCRIPTION = ("Command line: solve scenes and studies, list and describe them, plot, animate "
               "and export results.")


def version_text() -> str:
    """What ``fipymodel --version`` prints: fipymodel's, FiPy's and Python's versions."""
    import platform
    from fipymodel.version import __version__
    try:
        import fipy
        fipy_version = fipy.__version__
    except Exception as exc:                 # noqa: BLE001 - a broken FiPy is reported, not raised
        fipy_version = f"not importable ({type(exc).__name__}: {exc})"
    return (f"fipymodel {__version__} (FiPy {fipy_version}, Python {platform.python_version()}, "
            f"{platform.python_implementation()})")


class _Version(argparse.Action):
    """``--version``: print :func:`version_text` and exit 0 (FiPy imported only then)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help="print fipymodel's, FiPy's and Python's versions and exit"):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(version_text())
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    """The parser of every command; ``args.command`` names the one given."""
    p = argparse.ArgumentParser(prog="fipymodel", description=DESCRIPTION)
    p.add_argument("--version", action=_Version)
    sub = p.add_subparsers(dest="command", required=True)
    names = ", ".join(sorted(PARAMETERS))

    def scene_args(sp):
        sp.add_argument("scene", nargs="?", default="paper",
                        help=f"built-in scene ({', '.join(SCENES)}) or a scene file "
                             "FILE.toml; default: paper")
        sp.add_argument("--n", type=int, default=None, help="cells per unit length (h = 1/n)")
        sp.add_argument("--set", action="append", metavar="NAME=VALUE",
                        help=f"change one parameter (repeatable); names: {names}")

    def result_args(sp, image: str = "", time: str = ""):
        """FILE.nc and --sel; --time if ``time`` (its help); --field, --out, --cmap for an image."""
        sp.add_argument("file", metavar="FILE.nc", help="a result written by run or study")
        sp.add_argument("--sel", action="append", metavar="NAME=VALUE",
                        help="one case of a study: a swept parameter and its value (nearest "
                             "for numbers; repeatable, one per swept dimension: a study is "
                             "refused without a value for each)")
        if time:
            sp.add_argument("--time", type=float, metavar="T", help=time)
        if image:
            sp.add_argument("--field", default=None,
                            help="a variable (vx, vy, p, J, eta, half_vorticity; omega, T, Phi "
                                 "when solved) or speed, |vx|, |vy|; "
                                 "default: J if the result has it, else speed")
            sp.add_argument("--out", metavar=f"FILE.{image}",
                            help=f"the {image.upper()} to write, replaced if it exists (as run "
                                 f"replaces its --out); default: FILE.{image} beside FILE.nc, "
                                 f"or FILE-1.{image}, ... if it exists (never replaced)")
            sp.add_argument("--cmap", metavar="NAME",
                            help="a matplotlib colour map (default: viridis for fields of one "
                                 "sign, such as J, eta, speed, T, Phi; RdBu_r centred on 0 for "
                                 "vx, omega, the half-vorticity and fields of both signs, such "
                                 "as p when it has both)")

    run = sub.add_parser("run", help="solve a scene and write its dataset")
    scene_args(run)
    run.add_argument("--out", metavar="FILE.nc",
                     help="write the dataset to netCDF (replacing a complete FILE.nc; a "
                          "partial one is refused without --resume); default: SCENE_nN.nc in "
                          "the current folder, or SCENE_nN-1.nc, ... if it exists")
    run.add_argument("--resume", action="store_true",
                     help="continue the partial transient in --out FILE.nc (written snapshot by "
                          "snapshot) from its last snapshot; its scene must be this one")
    run.add_argument("--save-scene", metavar="FILE.toml",
                     help="write the scene as run (every parameter) to a scene file")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.add_argument("-v", "--verbose", action="store_true", help="log residuals")
    study = sub.add_parser("study", help="run a parametric sweep from a study file")
    study.add_argument("spec", metavar="SPEC.toml", help="[scene] table + [sweep] axes")
    study.add_argument("--out", default="study.nc", metavar="FILE.nc")
    study.add_argument("--workers", type=int, default=None,
                       help="local worker processes (default: number of CPUs; 1 = serial)")
    study.add_argument("--scheduler", metavar="ADDRESS",
                       help="run the cases on this dask.distributed scheduler (tcp://host:port)")
    study.add_argument("--store", metavar="DIR",
                       help="directory keeping each finished case, so that a rerun skips it "
                            "(default: OUT.cases)")
    study.add_argument("--dask-timeout", type=float, default=60.0, metavar="SECONDS",
                       help="stop a --scheduler study when no worker is connected this long "
                            "(default 60; connecting takes at most 10 s)")
    study.add_argument("--quiet", action="store_true")
    sub.add_parser("scenes", help="list the built-in scenes")
    sub.add_parser("parameters", help="list every scene parameter: default, allowed range, unit, "
                                      "user and meaning")
    describe = sub.add_parser("describe", help="print the equations as assembled")
    scene_args(describe)
    plot = sub.add_parser("plot", help="map one field of a result file to a PNG")
    result_args(plot, "png", time="the snapshot nearest T of a transient (default: the last)")
    plot.add_argument("--streamlines", action="store_true", help="draw streamlines of (vx, vy)")
    animation = sub.add_parser("animate", help="animate one field of a transient result to a GIF, "
                                                "one frame per snapshot")
    result_args(animation, "gif")
    animation.add_argument("--fps", type=float, default=4.0, metavar="N",
                           help="frames per second, a positive number (default 4)")
    export = sub.add_parser("export", help="export a result to VTK files for ParaView")
    result_args(export, time="export only the snapshot nearest T of a transient")
    export.add_argument("--vtk", required=True, metavar="OUT.vtu",
                        help="the .vtu to write; a transient writes OUT_0000.vtu, ... and OUT.pvd")
    scene = sub.add_parser("scene", help="write the scene file that re-runs a result")
    scene.add_argument("file", metavar="RESULT.nc", help="a result written by run or study")
    scene.add_argument("--out", metavar="FILE.toml",
                       help="the scene file to write, replaced if it exists (as run replaces "
                            "its --out); default: print it")
    return p


#: the extension each netCDF or scene-file output must have: (command, flag) -> (suffix, what)
OUTPUT_SUFFIXES = {("run", "--out"): (".nc", "a netCDF result"),
                   ("run", "--save-scene"): (".toml", "a scene file (TOML)"),
                   ("study", "--out"): (".nc", "a netCDF study"),
                   ("scene", "--out"): (".toml", "a scene file (TOML)")}


def _inputs(args) -> list[tuple[str, str]]:
    """(what, path) of the files the command reads."""
    if args.command in ("run", "describe"):
        is_file = args.scene not in SCENES and os.path.isfile(args.scene)
        return [("the scene file", args.scene)] if is_file else []
    if args.command == "study":
        return [("the study file", args.spec)]
    if args.command in ("plot", "animate", "export", "scene"):
        return [("the result file", args.file)]
    return []


def _outputs(args) -> list[tuple[str, str]]:
    """(flag, path) of the files the command writes (plot's and animate's defaults too)."""
    if args.command == "run":
        return [(f, p) for f, p in (("--out", args.out), ("--save-scene", args.save_scene)) if p]
    if args.command == "study":
        return [("--out", args.out)]
    if args.command in ("plot", "animate"):
        suffix = ".png" if args.command == "plot" else ".gif"
        return [("--out", args.out or str(Path(args.file).with_suffix(suffix)))]
    if args.command == "export":
        return [("--vtk", args.vtk)]
    if args.command == "scene":
        return [("--out", args.out)] if args.out else []
    return []


def _same_file(a: str, b: str) -> bool:
    """Whether two paths name one file (one inode if both exist, else the resolved path)."""
    try:
        if os.path.exists(a) and os.path.exists(b):
            return os.path.samefile(a, b)
        return Path(a).resolve() == Path(b).resolve()
    except (OSError, ValueError):
        return False


def check_paths(args) -> None:
    """ParameterError, before anything is read or solved, if an output of the command
    is one of its inputs (``--out`` onto the scene or study file or the result drawn),
    two outputs are one file, or a netCDF or scene-file output has another extension
    (plot, animate and export check theirs: matplotlib's formats, .gif, .vtu).  A
    directory, a device or a FIFO is left to ``storage.check_output_path``, which
    says what it is."""
    outputs = _outputs(args)
    for flag, path in outputs:
        for what, source in _inputs(args):
            if _same_file(path, source):
                raise ParameterError(f"{flag} {path!r} is {what} {source!r} of this command: "
                                     f"writing it would destroy the input; give another {flag}")
    for k, (flag, path) in enumerate(outputs):
        for other, other_path in outputs[k + 1:]:
            if _same_file(path, other_path):
                raise ParameterError(f"{flag} {path!r} and {other} {other_path!r} are the same "
                                     "file: one would replace the other; give two names")
    for flag, path in outputs:
        suffix, what = OUTPUT_SUFFIXES.get((args.command, flag), (None, ""))
        plain = os.path.isfile(path) or not os.path.lexists(path)  # else check_output_path's
        if suffix and plain and Path(path).suffix.lower() != suffix:
            raise ParameterError(f"{flag} {path!r} must end in {suffix}: fipymodel "
                                 f"{args.command} writes {what} there, e.g. "
                                 f"{str(Path(path).with_suffix(suffix))!r}")
