"""The command line's arguments: one sub-parser per command (``cli.py`` runs them)."""

from __future__ import annotations

import argparse

from fipymodel.scenes.parameters import PARAMETERS
from fipymodel.scenes.scene import SCENES

__all__ = ["DESCRIPTION", "build_parser"]

DESCRIPTION = ("Command line: solve scenes and studies, list and describe them, plot, animate "
               "and export results.")


def build_parser() -> argparse.ArgumentParser:
    """The parser of every command; ``args.command`` names the one given."""
    p = argparse.ArgumentParser(prog="fipymodel", description=DESCRIPTION)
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
                             "for numbers; repeatable, one per swept dimension)")
        if time:
            sp.add_argument("--time", type=float, metavar="T", help=time)
        if image:
            sp.add_argument("--field", default=None,
                            help="a variable (vx, vy, p, J, eta, half_vorticity; omega, T, Phi "
                                 "when solved) or speed, |vx|, |vy|; "
                                 "default: J if the result has it, else speed")
            sp.add_argument("--out", metavar=f"FILE.{image}",
                            help=f"default: FILE.{image} beside FILE.nc")
            sp.add_argument("--cmap", metavar="NAME",
                            help="a matplotlib colour map (default: viridis; RdBu_r centred on 0 "
                                 "for p, vx, omega and fields of both signs)")

    run = sub.add_parser("run", help="solve a scene and write its dataset")
    scene_args(run)
    run.add_argument("--out", metavar="FILE.nc",
                     help="write the dataset to netCDF (replacing FILE.nc); default: "
                          "SCENE_nN.nc in the current folder, or SCENE_nN-1.nc, ... if it exists")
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
    export = sub.add_parser("export", help="export a result to VTK files for ParaView")
    result_args(export, time="export only the snapshot nearest T of a transient")
    export.add_argument("--vtk", required=True, metavar="OUT.vtu",
                        help="the .vtu to write; a transient writes OUT_0000.vtu, ... and OUT.pvd")
    return p
