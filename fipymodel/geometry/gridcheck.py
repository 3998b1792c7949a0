"""Does a grid represent the shape?  Outlet width, channel width, funnel and channel heights.

On the masked grid (``mesh.py``) a cell belongs to the medium when its centre
lies strictly inside, so the outlet is the bottom row of kept cells.  It is
exactly ``2 L0`` wide when the outlet corners ``x = +-L0`` fall on cell faces
(``h`` divides ``L - L0``; paper funnel: n a multiple of 10) and the walls are
45 degrees or steeper.  Otherwise it is not: n = 23 gives 0.478 instead of 0.4.

Two causes are told apart:

* **a bad n** - the corners fall between faces.  Judged against the width the
  same rule gives on a grid of the same spacing with the corners on faces
  (the best this n could do), a difference above ``OUTLET_TOLERANCE`` of
  ``2 L0`` is refused, naming the nearest good n on either side.
* **the wall rule** - walls flatter than 45 degrees put the centre of the
  first cell beyond each corner inside the medium at *every* n (m extra cells
  each side, ``tan(angle) < 1/(2m - 1)``): the outlet is ``2 L0 + 2 m h``
  wide at best.  No n nearby does better, so this is reported (a warning and
  the result's attributes), not refused.

A polygon (``polygon.py``) gets the funnel's outlet check: its grid must fit
the rectangle, resolve the outlet with ``MIN_OUTLET_CELLS`` cells and
represent the outlet (the length of its bottom edges) to ``OUTLET_TOLERANCE``
of the best this spacing allows, else the nearest good n is named.  The best
is the wall rule at each end of each opening, from the slope of the wall
leaving it (:func:`wall_rule_cells`: the funnel's for a funnel-shaped
polygon); the result records the represented outlet against the bottom
edges (:class:`PolygonRepresentation`).  A polygon's straight top part sets
the ``H1`` attribute of its result.

``OUTLET_TOLERANCE = 1 %``: the outflow through a slot grows faster than its
width (n = 23: width +19.6 %, outflow up to +46 %, about 2.4x), so 1 % of
width is at most about 2.5 % of outflow - below the discretisation error of
the outflow on the grids in use (3.6 % at n = 50, 2.4 % at n = 100, README
"Error against run time") - so an accepted grid does not dominate the error.
A funnel (``H - H1``) or straight channel (``H1``) under ``MIN_ROWS = 2``
cells high is refused too.  ``allow_inexact_grid = true`` (a scene parameter,
recorded in every result) allows both.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from fipymodel.geometry.polygon import Polygon
from fipymodel.geometry.shapes import Funnel, GeometryError
from fipymodel.parameter import number, switch, used_by

__all__ = ["GridRepresentation", "PolygonRepresentation", "InexactGridWarning", "represent",
           "check_grid", "wall_rule_cells",
           "nearest_good_n", "search_range", "is_good_n", "check_outlet_cells", "full_grid_size", "OUTLET_TOLERANCE", "MIN_ROWS",
           "MIN_OUTLET_CELLS", "N_MAX", "GRID_PARAMETERS"]

#: relative deviation of the represented outlet from the best the grid spacing allows
OUTLET_TOLERANCE = 0.01
#: the funnel and the straight channel must each be at least this many cells high
MIN_ROWS = 2
#: the outlet must be resolved by at least this many cells
MIN_OUTLET_CELLS = 4
#: largest n searched for a good grid (the upper bound of the parameter n)
N_MAX = 4000

#: the grid's parameters
GRID_PARAMETERS = used_by(
    "grid",
    number("n", int, 50, 4, N_MAX, "cells per unit length (h = 1/n; paper: 200)"),
    switch("allow_inexact_grid", False,
           "run a grid that misrepresents the funnel (outlet off by more than 1 % of 2 L0 "
           "from the best at its spacing, or the funnel or channel under 2 cells high); "
           "recorded in the result with outlet_width_represented"))


class InexactGridWarning(UserWarning):
    """The grid represents the shape wider than it is at every n (walls flatter than 45 degrees)."""


class ResolutionWarning(UserWarning):
    """A length of the model (the spin layer) is thinner than the grid can resolve."""


def full_grid_size(length: float, n: int, name: str) -> int:
    """Cells of spacing 1/n along ``length``; it must be a whole number."""
    cells = length * n
    count = int(round(cells))
    if abs(cells - count) > 1e-9 * max(1.0, cells):
        raise GeometryError(
            f"{name}={length} is not a whole number of cells at n={n} (h=1/{n}); "
            f"choose n so that {name}*n is an integer")
    return count


@dataclass(frozen=True)
class GridRepresentation:
    """How the grid of ``n`` cells per unit length represents a funnel.

    Widths are the represented ones (kept cells times h): ``outlet_width`` the
    bottom row, ``channel_width`` the top row.  ``best_outlet_width`` is what
    the strict-inside rule gives at this spacing with the outlet corners on
    cell faces; ``funnel_rows`` and ``channel_rows`` are ``H2 n`` and ``H1 n``.
    """

    geometry: Funnel
    n: int
    outlet_cells: int
    outlet_width: float
    channel_width: float
    best_outlet_width: float
    funnel_rows: float
    channel_rows: float

    @property
    def outlet_error(self) -> float:
        """(represented - 2 L0) / (2 L0)."""
        return self.outlet_width / (2 * self.geometry.L0) - 1.0

    @property
    def best_outlet_error(self) -> float:
        return self.best_outlet_width / (2 * self.geometry.L0) - 1.0

    def problems(self) -> list[str]:
        """Why this n misrepresents the shape (empty: it does not)."""
        g, out = self.geometry, []
        if abs(self.outlet_error) > abs(self.best_outlet_error) + OUTLET_TOLERANCE:
            best = ("" if self.best_outlet_error == 0 else
                    f"; walls at {g.angle_deg:.1f} degrees are {self.best_outlet_width:.4g} wide "
                    f"at best at this spacing")
            out.append(f"the outlet is {self.outlet_width:.4g} wide on the grid instead of "
                       f"2*L0={2 * g.L0:g} ({100 * self.outlet_error:+.1f} %{best}; allowed: "
                       f"{100 * OUTLET_TOLERANCE:g} %)")
        if not g.is_channel and self.funnel_rows < MIN_ROWS - 1e-9:
            out.append(f"the funnel (H - H1 = {g.H2:.4g}) spans {self.funnel_rows:.3g} rows "
                       f"of cells (at least {MIN_ROWS})")
        if self.channel_rows < MIN_ROWS - 1e-9:
            out.append(f"the straight channel (H1 = {g.H1:.4g}) spans {self.channel_rows:.3g} "
                       f"rows of cells (at least {MIN_ROWS})")
        return out

    def wall_rule_excess(self) -> bool:
        """Wider than 2 L0 beyond the tolerance only because the walls are flatter than 45 degrees."""
        return not self.problems() and abs(self.outlet_error) > OUTLET_TOLERANCE

    def note(self) -> str:
        """One line for the result's attributes: 'none' or what is represented inexactly."""
        if self.wall_rule_excess():
            return (f"walls at {self.geometry.angle_deg:.1f} degrees (flatter than 45) are "
                    f"represented wider at every n: outlet {self.outlet_width:.4g} instead of "
                    f"2*L0={2 * self.geometry.L0:g} ({100 * self.outlet_error:+.1f} %)")
        problems = self.problems()
        return "; ".join(problems) if problems else "none"

    def attrs(self) -> dict:
        """Result attributes: the represented widths, the outlet's relative error, the note."""
        return {"outlet_width_represented": self.outlet_width,
                "channel_width_represented": self.channel_width,
                "outlet_width_error": self.outlet_error, "grid_note": self.note()}


@dataclass(frozen=True)
class PolygonRepresentation:
    """How the grid of ``n`` cells per unit length represents a polygon.

    ``outlet_width`` and ``channel_width`` are the kept cells of the bottom
    and top rows times h; ``outlet_cells`` the narrowest opening of the
    bottom row in cells (at most the outlet edges' length times n).
    """

    geometry: Polygon
    n: int
    outlet_cells: int
    outlet_width: float
    channel_width: float
    best_outlet_width: float = math.nan

    @property
    def outlet_error(self) -> float:
        """(represented - bottom edges' length) / bottom edges' length."""
        return self.outlet_width / self.geometry.outlet_width - 1.0

    @property
    def best_outlet_error(self) -> float:
        return self.best_outlet_width / self.geometry.outlet_width - 1.0

    def problems(self) -> list[str]:
        """Why this n misrepresents the outlet (the funnel's 1 % rule; empty: it does not)."""
        if not math.isfinite(self.best_outlet_width):
            return []
        if abs(self.outlet_error) <= abs(self.best_outlet_error) + OUTLET_TOLERANCE:
            return []
        edges = ", ".join(map(str, self.geometry.outlet_edges()))
        best = ("" if abs(self.best_outlet_error) < 1e-12 else
                f"; its walls give {self.best_outlet_width:.4g} at best at this spacing")
        return [f"the outlet is {self.outlet_width:.4g} wide on the grid instead of "
                f"{self.geometry.outlet_width:.4g} (bottom edge {edges}; "
                f"{100 * self.outlet_error:+.1f} %{best}; allowed: {100 * OUTLET_TOLERANCE:g} %)"]

    def wall_rule_excess(self) -> bool:
        return False

    def note(self) -> str:
        edges = ", ".join(map(str, self.geometry.outlet_edges()))
        problems = self.problems()
        return (f"polygon: outlet represented {self.outlet_width:.4g} wide against "
                f"{self.geometry.outlet_width:.4g} of its bottom edge {edges} "
                f"({100 * self.outlet_error:+.1f} %)"
                + (f"; {'; '.join(problems)}" if problems else ""))

    def attrs(self) -> dict:
        """Result attributes: the represented widths, the outlet's error, the note and the
        shape (the H1 and L0 it sets are the scene's own)."""
        return {"outlet_width_represented": self.outlet_width,
                "channel_width_represented": self.channel_width,
                "outlet_width_error": self.outlet_error, "grid_note": self.note(),
                "shape": self.geometry.to_text()}


def _kept(geometry: Funnel | Polygon, x, y: float) -> np.ndarray:
    return np.asarray(geometry.contains(np.asarray(x, dtype=float), np.full(np.shape(x), y)))


def _narrowest_run(kept: np.ndarray) -> int:
    """Length of the shortest run of True in ``kept`` (0 if none)."""
    edges = np.diff(np.concatenate([[0], kept.astype(int), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return int((ends - starts).min()) if starts.size else 0


def wall_rule_cells(slope: float) -> int:
    """Cells the strict-inside rule adds (positive) or drops (negative) beyond an end of
    the outlet on the face, in the bottom row, where the wall leaving that end runs
    ``slope`` = |dx/dy| outward (positive) or inward (negative): the centres at
    ``(k + 1/2) h`` past the end lie inside when ``2k + 1 < slope`` (at 45 degrees
    none), and those before it outside when ``2k + 1 <= -slope``."""
    if slope >= 0:
        return max(0, math.ceil((slope - 1.0) / 2.0 - 1e-9))
    return -int(math.floor((1.0 - slope) / 2.0 + 1e-9))


def _outlet_ends(geometry: Polygon) -> tuple[float, list[float]]:
    """(total length of the openings on y = 0, the outward slope of the wall at each end)."""
    points, k = geometry.vertices, len(geometry.vertices)
    spans = sorted(tuple(sorted((points[e][0], points[(e + 1) % k][0])))
                   for e in geometry.outlet_edges())
    merged: list[list[float]] = []
    for a, b in spans:                              # collinear outlet edges: one opening
        if merged and a <= merged[-1][1] + geometry.eps:
            merged[-1][1] = max(merged[-1][1], b)
        else:
            merged.append([a, b])
    slopes = []
    for a, b in merged:
        for x_end, outward in ((a, -1.0), (b, 1.0)):
            vertex = min(range(k), key=lambda v: math.dist(points[v], (x_end, 0.0)))
            for other in (points[(vertex - 1) % k], points[(vertex + 1) % k]):
                if other[1] > geometry.eps:        # the wall going up from this end
                    slopes.append(outward * (other[0] - x_end) / other[1])
                    break
    return sum(b - a for a, b in merged), slopes


def _represent_polygon(geometry: Polygon, n: int, xc: np.ndarray) -> PolygonRepresentation:
    h = 1.0 / n
    bottom = _kept(geometry, xc, 0.5 * h)
    top = _kept(geometry, xc, geometry.H - 0.5 * h)
    nominal = int(math.floor(geometry.outlet_width * n + 1e-9))
    width, slopes = _outlet_ends(geometry)
    best = min(max(width + h * sum(wall_rule_cells(s) for s in slopes), 0.0), 2 * geometry.L)
    return PolygonRepresentation(
        geometry=geometry, n=int(n), outlet_cells=min(_narrowest_run(bottom), nominal),
        outlet_width=float(np.count_nonzero(bottom) * h),
        channel_width=float(np.count_nonzero(top) * h), best_outlet_width=best)


def represent(geometry: Funnel | Polygon, n: int) -> GridRepresentation | PolygonRepresentation:
    """The widths and heights of ``geometry`` on the masked grid of spacing 1/n (no mesh built)."""
    h = 1.0 / n
    nx = full_grid_size(2 * geometry.L, n, "2L")
    full_grid_size(geometry.H, n, "H")
    xc = -geometry.L + (np.arange(nx) + 0.5) * h
    if isinstance(geometry, Polygon):
        return _represent_polygon(geometry, n, xc)
    bottom = int(np.count_nonzero(_kept(geometry, xc, 0.5 * h)))
    top = int(np.count_nonzero(_kept(geometry, xc, geometry.H - 0.5 * h)))
    if geometry.is_channel:
        best = 2 * geometry.L
    else:
        # corners on faces: the centres L0 + (k + 1/2) h beyond each corner that the rule keeps
        beyond = geometry.L0 + (np.arange(nx) + 0.5) * h
        beyond = beyond[beyond < geometry.L]
        extra = int(np.count_nonzero(np.cumprod(_kept(geometry, beyond, 0.5 * h))))
        best = min(2 * geometry.L0 + 2 * extra * h, 2 * geometry.L)
    return GridRepresentation(
        geometry=geometry, n=int(n), outlet_cells=min(bottom, int(math.floor(2 * geometry.L0 * n + 1e-9))),
        outlet_width=bottom * h, channel_width=top * h, best_outlet_width=best,
        funnel_rows=0.0 if geometry.is_channel else geometry.H2 * n, channel_rows=geometry.H1 * n)


def is_good_n(geometry: Funnel | Polygon, n: int) -> bool:
    """True when a grid of n cells per unit length can be built and represents the shape."""
    try:
        rep = represent(geometry, n)
    except GeometryError:
        return False
    return rep.outlet_cells >= MIN_OUTLET_CELLS and not rep.problems()


def search_range(n: int) -> tuple[int, int]:
    """The n that ``nearest_good_n`` looks at: n/4 to 4 n, within [4, N_MAX]."""
    return max(4, n // 4), min(N_MAX, 4 * n)


def nearest_good_n(geometry: Funnel | Polygon, n: int) -> tuple[int | None, int | None]:
    """The nearest good n below and above ``n`` (None where there is none in ``search_range``)."""
    low, high = search_range(n)
    lower = next((m for m in range(n - 1, low - 1, -1) if is_good_n(geometry, m)), None)
    upper = next((m for m in range(n + 1, high + 1) if is_good_n(geometry, m)), None)
    return lower, upper


def check_outlet_cells(geometry: Funnel | Polygon, n: int
                       ) -> GridRepresentation | PolygonRepresentation:
    """The representation, or GeometryError when the outlet has too few cells."""
    rep = represent(geometry, n)
    if isinstance(geometry, Polygon):
        if rep.outlet_cells < MIN_OUTLET_CELLS:
            width = geometry.outlet_width
            need = math.ceil(MIN_OUTLET_CELLS / width - 1e-9)
            raise GeometryError(
                f"grid n={n} (h={1 / n:.4g}) resolves the shape's outlet (bottom edge "
                f"{', '.join(map(str, geometry.outlet_edges()))}, width {width:.4g}) with "
                f"{rep.outlet_cells} cells; at least {MIN_OUTLET_CELLS} are needed: increase n "
                f"(about n >= {need}) or widen the outlet")
        return rep
    # both the nominal width 2 L0 n and the cells the strict-inside rule keeps in
    # the bottom row (fewer, or for walls flatter than 45 degrees more) must reach it
    if rep.outlet_cells < MIN_OUTLET_CELLS:
        need = MIN_OUTLET_CELLS / (2 * geometry.L0)
        hint = f"about n >= {math.ceil(need)}" if need <= N_MAX else f"n > {N_MAX} would be needed"
        raise GeometryError(
            f"grid n={n} resolves the outlet (width 2*L0={2 * geometry.L0}) with "
            f"{rep.outlet_cells} cells; at least {MIN_OUTLET_CELLS} are needed: increase n "
            f"({hint}) or L0")
    return rep


def check_grid(geometry: Funnel | Polygon, n: int, *, allow_inexact: bool = False
               ) -> GridRepresentation | PolygonRepresentation:
    """Refuse an n that misrepresents ``geometry``; warn when no n can represent it exactly.

    Raises GeometryError naming the nearest good n below and above (unless
    ``allow_inexact``); warns :class:`InexactGridWarning` for walls flatter
    than 45 degrees, which are represented wider at every n.  A polygon's
    outlet is checked as the funnel's (:class:`PolygonRepresentation`).
    """
    rep = check_outlet_cells(geometry, n)
    problems = rep.problems()
    if problems and not allow_inexact:
        lower, upper = nearest_good_n(geometry, n)
        good = (" and ".join(f"n={m}" for m in (lower, upper) if m is not None)
                or "none from n={} to n={}".format(*search_range(n)))
        raise GeometryError(f"grid n={n} misrepresents the shape: {'; '.join(problems)}. "
                            f"Nearest good n: {good}; or set allow_inexact_grid=true to run it "
                            "anyway (recorded in the result)")
    if rep.wall_rule_excess():
        extra = round((rep.best_outlet_width - 2 * geometry.L0) * n / 2)
        # no n in the text and one location (the scene's check): Python's filter shows
        # it once per shape, not again for each grid-sequencing level
        warnings.warn(
            f"funnel walls at {geometry.angle_deg:.1f} degrees are flatter than 45: at every n "
            f"the grid keeps {extra} extra cell{'s' if extra != 1 else ''} beyond each end of "
            f"the outlet row, so the outlet is represented wider than 2*L0={2 * geometry.L0:g} "
            f"by up to {2 * extra}/n (relative {extra / geometry.L0:.3g}/n); each result records "
            "outlet_width_represented and grid_note", InexactGridWarning, stacklevel=2)
    return rep
