"""What every teaching demo needs besides its physics: the mode, where results go, its numbers.

A demo starts with ``lesson = Lesson("channel_simple")`` and then reads as a lesson:

* ``lesson.quick``: smaller grids (the tests use them).  Set by the environment
  variable ``FIPYMODEL_DEMO_QUICK=1``, or by ``--quick`` when the demo runs as a
  script.  In a notebook kernel the command line is the kernel's, not the
  demo's, so there only the environment counts.
* ``lesson.out_dir``: ``FIPYMODEL_DEMO_OUT_DIR``, or ``--out-dir DIR`` as a script,
  else ``studies/output/demos/`` found from this file (not the current folder).
* ``lesson.result(name=value, ...)`` prints ``RESULT name=value ...`` and writes
  every number so far, with the mode, to ``<out_dir>/<demo>.json``;
  ``lesson.save(fig)`` writes ``<out_dir>/<demo>.png``.
"""

from __future__ import annotations

import argparse
import json
import numbers
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

QUICK_ENV = "FIPYMODEL_DEMO_QUICK"
OUT_DIR_ENV = "FIPYMODEL_DEMO_OUT_DIR"
DEFAULT_OUT_DIR = Path(__file__).resolve().parents[1] / "output" / "demos"
TRUE, FALSE = ("1", "true", "yes", "on"), ("", "0", "false", "no", "off")


def in_kernel() -> bool:
    """True inside a Jupyter (ipykernel) kernel, where ``sys.argv`` is the kernel's."""
    return "ipykernel" in sys.modules


def env_flag(environ: Mapping[str, str], name: str) -> bool:
    """The boolean environment variable ``name`` (unset: False)."""
    value = environ.get(name, "").strip().lower()
    if value not in TRUE + FALSE:
        raise ValueError(f"environment variable {name}={environ[name]!r}: "
                         f"allowed values are {', '.join(repr(v) for v in TRUE + FALSE)}")
    return value in TRUE


class Lesson:
    """The mode, output folder and reported numbers of the demo ``name``.

    Parameters
    ----------
    name
        The demo's name: its figure is ``<name>.png``, its numbers ``<name>.json``.
    argv
        Command-line arguments (``--quick``, ``--out-dir DIR``); default: the
        script's ``sys.argv[1:]``, none inside a notebook kernel.
    environ
        Where ``FIPYMODEL_DEMO_QUICK`` and ``FIPYMODEL_DEMO_OUT_DIR`` are read; default
        ``os.environ``.
    """

    def __init__(self, name: str, argv: Sequence[str] | None = None,
                 environ: Mapping[str, str] | None = None) -> None:
        environ = os.environ if environ is None else environ
        if argv is None:
            argv = [] if in_kernel() else sys.argv[1:]
        if not in_kernel():
            import matplotlib
            matplotlib.use("Agg")          # a script writes its figure; it does not show it
        parser = argparse.ArgumentParser(prog=f"{name}.py", description=f"teaching demo {name}")
        parser.add_argument("--quick", action="store_true", help="smaller grids (for the tests)")
        parser.add_argument("--out-dir", help=f"folder for {name}.png and {name}.json "
                                              f"(default: {DEFAULT_OUT_DIR})")
        args = parser.parse_args(argv)
        self.name = name
        self.quick = args.quick or env_flag(environ, QUICK_ENV)
        self.out_dir = Path(args.out_dir or environ.get(OUT_DIR_ENV) or DEFAULT_OUT_DIR)
        self.results: dict[str, float] = {}

    @property
    def mode(self) -> str:
        """``"quick"`` or ``"full"``."""
        return "quick" if self.quick else "full"

    def result(self, values: Mapping[str, float] | None = None, /, **more: float) -> None:
        """Print ``RESULT name=value ...`` (what the tests parse) and write every
        result so far to ``<out_dir>/<demo>.json``.

        Names that are not Python identifiers go in the mapping ``values``.
        """
        new = {**(values or {}), **more}
        for key, value in new.items():
            if isinstance(value, bool):
                value = int(value)
            if not isinstance(value, numbers.Real):
                raise TypeError(f"result {key}={value!r}: a result must be a real number")
            self.results[key] = int(value) if isinstance(value, numbers.Integral) else float(value)
        print("RESULT " + " ".join(f"{key}={self.results[key]:.6g}" for key in new))
        self.out_dir.mkdir(parents=True, exist_ok=True)
        record = {"demo": self.name, "mode": self.mode, "results": self.results}
        (self.out_dir / f"{self.name}.json").write_text(json.dumps(record, indent=1) + "\n")

    def save(self, fig) -> None:
        """Write ``fig`` (a Figure or an Axes) to ``<out_dir>/<demo>.png`` and say where."""
        from fipymodel import plotting
        print("written", plotting.save(fig, self.out_dir / f"{self.name}.png"))
