"""A GIF of a transient result: one frame per snapshot on one colour range.

    import fipymodel as fm
    ds = fm.solve(fm.scene("paper-startup", n=20))
    fm.plotting.animate(ds, "J", "out/startup_J.gif")

Written with matplotlib's ``PillowWriter`` (pillow comes with matplotlib),
into memory; then the GIF file is written atomically
(:func:`fipymodel.output.storage.write_file`: a full disk or a kill leaves the
previous GIF; a failed write raises OutputError naming the file).
"""

from __future__ import annotations

import io
import math
import numbers
from pathlib import Path

import xarray as xr

from fipymodel.scenes.parameters import ParameterError
from fipymodel.output.selection import default_field, field_array, select_case
from fipymodel.output.storage import check_output_path, write_file

__all__ = ["animate"]


def animate(ds: xr.Dataset, field: str | None, out, *, sel: dict | None = None,
            cmap: str | None = None, vmin: float | None = None, vmax: float | None = None,
            fps: float = 4.0, dpi: int = 100) -> Path:
    """Write a GIF of ``field`` (None: J if present, else speed) over the snapshots of ``ds``.

    One frame per snapshot, its time in the title; the colour range is the
    same in every frame: :func:`~fipymodel.output.plotting.colour_scale` of
    all snapshots' values (``vmin``, ``vmax`` and ``cmap`` as in
    :func:`~fipymodel.output.plotting.field_map`).  ``sel``: one case of a
    study (:func:`~fipymodel.output.selection.select_case`).  A steady
    result is refused.  ``fps``: frames per second of the GIF, a positive
    number (default 4).  Returns the path written.
    """
    from matplotlib.animation import PillowWriter
    from matplotlib.figure import Figure
    from fipymodel.output.plotting import colour_scale, field_map
    if isinstance(fps, bool) or not isinstance(fps, numbers.Real) or not 0 < fps < math.inf:
        raise ParameterError(f"fps={fps!r}: the frames per second must be a positive number, "
                             "e.g. 4")
    out = Path(out)
    if out.suffix.lower() != ".gif":
        raise ParameterError(f"out={str(out)!r}: an animation is written as a GIF; give a file "
                             "name ending in .gif")
    check_output_path(out, "out", example="movie.gif")
    ds = select_case(ds, sel)
    if "time" not in ds.dims:
        raise ParameterError("animate needs a transient result (a time dimension); this one is "
                             "steady: draw it with field_map or fipymodel plot")
    field = default_field(ds) if field is None else field
    vmin, vmax, cmap, _ = colour_scale(field, field_array(ds, field).values, vmin, vmax, cmap)
    fig = Figure(figsize=(6.4, 5.4))
    ax = fig.add_subplot()
    gif = io.BytesIO()
    gif.name = "animation.gif"                   # pillow takes the format from the name
    writer = PillowWriter(fps=fps)
    with writer.saving(fig, str(out), dpi):
        writer.outfile = gif                     # the GIF is made here when saving ends
        for k, t in enumerate(ds["time"].values):
            ax.clear()
            field_map(ds, field, ax=ax, time=float(t), cmap=cmap, vmin=vmin, vmax=vmax,
                      colorbar=k == 0)
            writer.grab_frame()
    return write_file(out, lambda tmp: tmp.write_bytes(gif.getvalue()),
                      size_hint=gif.getbuffer().nbytes, what="animation")
