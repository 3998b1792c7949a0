"""A crusher of any polygonal shape: ``shape = [[x, y], ...]`` in the rectangle.

The polygon lies in ``[-L, L] x [0, H]``, is simple (no two edges cross or
touch, except neighbours at their shared vertex), and has an edge on the top
``y = H`` (the inlet) and one on the bottom ``y = 0`` (the outlet).  Edge
``k`` joins vertex ``k`` to vertex ``k + 1`` (the last to the first); do not
repeat the first vertex at the end.

The mask rule of docs/model.md section 3 applies as for the funnel
(``Funnel.contains``): a point is in the medium when it lies strictly inside,
and further than ``tol`` from every edge measured along x (along y for a
horizontal edge), so that cell centres on a slanted edge are excluded on both
sides alike.  Each edge's crossing of a row is computed from its lower end,
``x_low + (y - y_low) (x_high - x_low) / (y_high - y_low)``, the funnel's own
formula, so the funnel's polygon gives the funnel's mask bit for bit.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np

from fipymodel.geometry.shapes import GeometryError

__all__ = ["Polygon", "ON_EDGE"]

#: a vertex within ON_EDGE * max(L, H) of the rectangle's side lies on it
ON_EDGE = 1e-12


def _orientation(a, b, c, eps: float) -> int:
    """Sign of the cross product (b - a) x (c - a); 0 within ``eps``."""
    cross = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    return 0 if abs(cross) <= eps else (1 if cross > 0 else -1)


def _within(a, b, c) -> bool:
    """Whether ``c``, on the line through ``a`` and ``b``, lies between them."""
    return all(min(a[i], b[i]) <= c[i] <= max(a[i], b[i]) for i in (0, 1))


def _segments_meet(p, q, r, s, eps: float) -> bool:
    """True when the segments pq and rs have a point in common: they cross properly,
    or an end point of one lies on the other (an end point on the other's line but
    beyond its ends is no contact: collinear runs of vertices are allowed)."""
    o1, o2 = _orientation(p, q, r, eps), _orientation(p, q, s, eps)
    o3, o4 = _orientation(r, s, p, eps), _orientation(r, s, q, eps)
    if o1 * o2 < 0 and o3 * o4 < 0:
        return True
    return ((o1 == 0 and _within(p, q, r)) or (o2 == 0 and _within(p, q, s))
            or (o3 == 0 and _within(r, s, p)) or (o4 == 0 and _within(r, s, q)))


@dataclass(frozen=True)
class Polygon:
    """A simple polygon in ``[-L, L] x [0, H]`` with an inlet and an outlet edge.

    Parameters
    ----------
    vertices : ``((x, y), ...)``, at least 3, in either orientation.
    H : height of the rectangle (inlet at y = H, outlet at y = 0).
    L : half-width of the rectangle.

    Raises GeometryError naming the vertex outside the rectangle (index and
    coordinates), the two edges that cross (indices), or the missing inlet or
    outlet edge.
    """

    vertices: tuple[tuple[float, float], ...]
    H: float = 1.0
    L: float = 0.5

    def __post_init__(self):
        points = tuple((float(x), float(y)) for x, y in self.vertices)
        object.__setattr__(self, "vertices", points)
        if len(points) < 3:
            raise GeometryError(f"shape has {len(points)} vertices; a polygon needs at least 3")
        self._check_rectangle()
        self._check_simple()
        if not self.inlet_edges():
            raise GeometryError(f"shape has no inlet: no edge lies on the top y = H={self.H} "
                                f"(vertices on it: {self._on_line(1, self.H)}); the medium must "
                                "be fed along an edge of the top")
        if not self.outlet_edges():
            raise GeometryError(f"shape has no outlet: no edge lies on the bottom y = 0 "
                                f"(vertices on it: {self._on_line(1, 0.0)}); the medium must "
                                "leave along an edge of the bottom")

    # -- validation ----------------------------------------------------------------

    @property
    def eps(self) -> float:
        """The length below which two points or a point and a line count as one."""
        return ON_EDGE * max(self.L, self.H)

    def _check_rectangle(self):
        eps = self.eps
        for k, (x, y) in enumerate(self.vertices):
            if not (-self.L - eps <= x <= self.L + eps and -eps <= y <= self.H + eps):
                raise GeometryError(
                    f"shape vertex {k} ({x:g}, {y:g}) lies outside the rectangle "
                    f"[-L, L] x [0, H] = [{-self.L:g}, {self.L:g}] x [0, {self.H:g}]")

    def _check_simple(self):
        points, k = self.vertices, len(self.vertices)
        for i in range(k):
            if math.dist(points[i], points[(i + 1) % k]) <= self.eps:
                raise GeometryError(
                    f"shape vertices {i} and {(i + 1) % k} are the same point {points[i]}: "
                    "an edge of zero length (do not repeat the first vertex at the end)")
        eps = self.eps ** 2
        edges = [(points[i], points[(i + 1) % k]) for i in range(k)]
        for i in range(k):
            for j in range(i + 1, k):
                p, q = edges[i]
                r, s = edges[j]
                if j == i + 1 or (i == 0 and j == k - 1):
                    # neighbours share a vertex; they must not fold back onto each other
                    a, b, c = (p, q, s) if j == i + 1 else (q, p, r)
                    folds = (_orientation(a, b, c, eps) == 0
                             and (b[0] - a[0]) * (c[0] - b[0]) + (b[1] - a[1]) * (c[1] - b[1]) < 0)
                    if not folds:
                        continue
                    how = f"overlap (the outline folds back at vertex {j if j == i + 1 else 0})"
                elif _segments_meet(p, q, r, s, eps):
                    how = "cross or touch"
                else:
                    continue
                raise GeometryError(
                    f"shape edges {i} {p}-{q} and {j} {r}-{s} {how}: the polygon must be "
                    "simple (not self-intersecting)")

    def _on_line(self, axis: int, value: float) -> list[int]:
        return [k for k, v in enumerate(self.vertices) if abs(v[axis] - value) <= self.eps]

    # -- edges ---------------------------------------------------------------------

    def edges(self) -> np.ndarray:
        """``(k, 2, 2)``: edge k from vertex k to vertex k + 1, as ``[[x0, y0], [x1, y1]]``."""
        points = np.asarray(self.vertices, dtype=float)
        return np.stack([points, np.roll(points, -1, axis=0)], axis=1)

    def _edges_on(self, y: float) -> list[int]:
        ends = self.edges()[:, :, 1]
        return [int(k) for k in np.flatnonzero(np.all(np.abs(ends - y) <= self.eps, axis=1))]

    def inlet_edges(self) -> list[int]:
        """Indices of the edges on the top y = H."""
        return self._edges_on(self.H)

    def outlet_edges(self) -> list[int]:
        """Indices of the edges on the bottom y = 0."""
        return self._edges_on(0.0)

    def _width(self, edges: list[int]) -> float:
        e = self.edges()[edges]
        return float(np.abs(e[:, 1, 0] - e[:, 0, 0]).sum())

    @property
    def outlet_width(self) -> float:
        """Total length of the outlet edges."""
        return self._width(self.outlet_edges())

    @property
    def inlet_width(self) -> float:
        """Total length of the inlet edges."""
        return self._width(self.inlet_edges())

    @property
    def H1(self) -> float | None:
        """Height of the straight top part, or None when there is none.

        The straight part is where both walls next to a single inlet edge are
        vertical (successive vertical edges count as one wall): H1 is the
        shorter of the two vertical walls.  None when the polygon has more
        than one inlet edge or a wall next to the inlet is not vertical.
        """
        inlet = self.inlet_edges()
        if len(inlet) != 1:
            return None
        k = len(self.vertices)
        start, end = inlet[0], (inlet[0] + 1) % k
        drops = [self._vertical_drop(end, +1), self._vertical_drop(start, -1)]
        return None if min(drops) <= 0 else min(drops)

    def _vertical_drop(self, vertex: int, step: int) -> float:
        """How far the wall leaving ``vertex`` (along ``step``) runs straight down."""
        k, points = len(self.vertices), self.vertices
        x0, y0 = points[vertex]
        lowest = y0
        for _ in range(k - 1):
            nxt = (vertex + step) % k
            x, y = points[nxt]
            if abs(x - x0) > self.eps or y >= lowest:
                break
            lowest, vertex = y, nxt
        return y0 - lowest

    # -- the mask ------------------------------------------------------------------

    def contains(self, x, y, tol: float = 1e-9):
        """True where (x, y) lies strictly inside and more than ``tol`` from every edge.

        The distance is taken along x for a non-horizontal edge (as the
        funnel's ``|x| < half_width(y) - tol``) and along y for a horizontal one.
        """
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        crossings = np.zeros(np.broadcast(x, y).shape, dtype=int)
        near = np.zeros(crossings.shape, dtype=bool)
        for (x0, y0), (x1, y1) in self.edges():
            if y0 == y1:
                near |= ((np.abs(y - y0) <= tol) & (x >= min(x0, x1) - tol)
                         & (x <= max(x0, x1) + tol))
                continue
            (xl, yl), (xh, yh) = ((x0, y0), (x1, y1)) if y0 < y1 else ((x1, y1), (x0, y0))
            at = xl + (y - yl) * (xh - xl) / (yh - yl)
            spans = (y >= yl) & (y <= yh)
            near |= spans & (np.abs(x - at) <= tol)
            crossings += (spans & (y < yh) & (x < at)).astype(int)     # half-open in y
        return (crossings % 2 == 1) & ~near

    # -- text ----------------------------------------------------------------------

    def outline(self) -> np.ndarray:
        """The closed outline ``(k + 1, 2)``: the vertices and the first again."""
        points = np.asarray(self.vertices, dtype=float)
        return np.vstack([points, points[:1]])

    def to_text(self) -> str:
        """The vertices as JSON text, ``[[x, y], ...]`` (a result attribute)."""
        return json.dumps([list(v) for v in self.vertices])

    @staticmethod
    def vertices_from_text(text: str) -> tuple[tuple[float, float], ...] | None:
        """The vertices written by :meth:`to_text`; None for "none"."""
        if text.strip().lower() == "none":
            return None
        return tuple((float(x), float(y)) for x, y in json.loads(text))
