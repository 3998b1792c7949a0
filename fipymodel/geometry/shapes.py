"""Crusher geometry: a straight channel above a funnel (MODEL.md section 3).

The medium occupies, in the rectangle ``-L < x < L, 0 < y < H``, the region

    |x| < L0 + (L - L0) * y / H2    for 0 <= y < H2 = H - H1   (the funnel)
    |x| < L                         for H2 <= y <= H           (the channel)

The wall angle with the horizontal follows from the shape:
``tan(angle) = H2 / (L - L0)``.  ``L0 == L`` is the straight channel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fipymodel.parameter import number, used_by

__all__ = ["Funnel", "GeometryError", "GEOMETRY_PARAMETERS"]

#: the shape's parameters (MODEL.md section 3; the defaults have 45 degree walls)
GEOMETRY_PARAMETERS = used_by(
    "geometry",
    number("H", float, 1.0, 0.0, 1e3, "total height", low_open=True),
    number("L", float, 0.5, 0.0, 1e3, "half-width of the channel", low_open=True),
    number("L0", float, 0.2, 0.0, 1e3, "outlet half-width (L0 = L: straight channel)",
           low_open=True),
    number("H1", float, 0.7, 0.0, 1e3, "height of the straight channel", low_open=True))


class GeometryError(ValueError):
    """A geometry that does not describe a closed crusher."""


@dataclass(frozen=True)
class Funnel:
    """Funnel-shaped crusher, non-dimensional (paper: H = 1, 2L = 1).

    Parameters
    ----------
    H : total height (inlet at y = H, outlet at y = 0).
    L : half-width of the straight channel.
    L0 : half-width of the outlet; ``L0 == L`` is a straight channel.
    H1 : height of the straight channel; the funnel is ``H2 = H - H1`` high.
    """

    H: float = 1.0
    L: float = 0.5
    L0: float = 0.2
    H1: float = 0.7

    def __post_init__(self):
        for name in ("H", "L", "L0", "H1"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise GeometryError(f"geometry parameter {name}={value!r} must be a finite number")
        if self.H <= 0 or self.L <= 0:
            raise GeometryError(f"H={self.H} and L={self.L} must be positive")
        if not 0 < self.L0 <= self.L:
            raise GeometryError(
                f"outlet half-width L0={self.L0} must lie in (0, L={self.L}]")
        if not 0 < self.H1 <= self.H:
            raise GeometryError(f"channel height H1={self.H1} must lie in (0, H={self.H}]")
        if self.L0 < self.L and self.H1 >= self.H:
            raise GeometryError(
                f"the funnel does not close: L0={self.L0} < L={self.L} needs a funnel "
                f"of positive height, but H1={self.H1} = H={self.H}; "
                "use H1 < H, or L0 = L for a straight channel")

    @classmethod
    def channel(cls, H: float = 1.0, L: float = 0.5) -> "Funnel":
        """Straight channel of height H and half-width L (no funnel)."""
        return cls(H=H, L=L, L0=L, H1=H)

    @classmethod
    def from_angle(cls, angle_deg: float, L0: float = 0.2, H: float = 1.0,
                   L: float = 0.5) -> "Funnel":
        """Funnel with a given wall angle (degrees from the horizontal)."""
        if not 0 < angle_deg < 90:
            raise GeometryError(f"angle={angle_deg} degrees must lie in (0, 90)")
        H2 = (L - L0) * math.tan(math.radians(angle_deg))
        if not 0 < H2 < H:
            raise GeometryError(
                f"a {angle_deg} degree funnel from L={L} to L0={L0} is H2={H2:.4g} high, "
                f"which does not fit in H={H}")
        return cls(H=H, L=L, L0=L0, H1=H - H2)

    @property
    def H2(self) -> float:
        """Height of the funnel part."""
        return self.H - self.H1

    @property
    def is_channel(self) -> bool:
        return self.L0 >= self.L

    @property
    def angle_deg(self) -> float:
        """Wall angle with the horizontal (90 for a straight channel)."""
        if self.is_channel:
            return 90.0
        return math.degrees(math.atan2(self.H2, self.L - self.L0))

    def half_width(self, y):
        """Half-width of the medium at height y (numpy-aware)."""
        import numpy as np
        y = np.asarray(y, dtype=float)
        if self.is_channel:
            return np.full_like(y, self.L)
        funnel = self.L0 + (self.L - self.L0) * y / self.H2
        return np.where(y < self.H2, funnel, self.L)

    def contains(self, x, y, tol: float = 1e-9):
        """True where (x, y) lies strictly inside the medium.

        Points within ``tol`` of a wall count as outside, so cell centres lying
        on a slanted wall are excluded on both sides alike (mirror symmetry).
        """
        import numpy as np
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        return (np.abs(x) < self.half_width(y) - tol) & (y > 0) & (y < self.H)
