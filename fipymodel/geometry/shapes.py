"""Crusher geometry: a straight channel above a funnel (docs/model.md section 3).

The medium occupies, in the rectangle ``-L < x < L, 0 < y < H``, the region

    |x| < L0 + (L - L0) * y / H2    for 0 <= y < H2 = H - H1   (the funnel)
    |x| < L                         for H2 <= y <= H           (the channel)

The wall angle with the horizontal follows from the shape:
``tan(angle) = H2 / (L - L0)``.  ``L0 == L`` is the straight channel.
``wall_angle`` is the alternative input: ``H1 = H - (L - L0) tan(angle)``
(:func:`channel_height`).  Any other shape is a polygon (``polygon.py``).

docs/model.md section 2: the paper's scalings give ``alpha g = H / H1``; a shape
that sets H1 is checked against it (:func:`check_scaling`, a
:class:`ScalingWarning`).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

from fipymodel.parameter import VERTICES, Parameter, ParameterError, choice, number, used_by

__all__ = ["Funnel", "GeometryError", "GEOMETRIES", "GEOMETRY_PARAMETERS", "ScalingWarning",
           "SCALING_TOLERANCE", "channel_height", "check_scaling"]

#: the shape's parameters (docs/model.md section 3; the defaults have 45 degree walls)
#: the two kinds of section: a plane crusher (a slot, per unit depth) or a round one
GEOMETRIES = ("plane", "axisymmetric")

GEOMETRY_PARAMETERS = used_by(
    "geometry",
    choice("geometry", GEOMETRIES, "plane",
           "plane section (flows and forces per length of depth) or axisymmetric: x is the "
           "radius r >= 0, the grid covers the half section 0 <= r <= L about the axis r = 0"),
    number("H", float, 1.0, 0.0, 1e3, "total height", low_open=True),
    number("L", float, 0.5, 0.0, 1e3, "half-width of the channel", low_open=True),
    number("L0", float, 0.2, 0.0, 1e3, "outlet half-width (L0 = L: straight channel)",
           low_open=True),
    number("H1", float, 0.7, 0.0, 1e3, "height of the straight channel", low_open=True),
    number("wall_angle", float, None, 0.0, 90.0,
           "funnel walls' angle to the horizontal in degrees, instead of H1: "
           "H1 = H - (L - L0) tan(wall_angle)", low_open=True, unit="degree", optional=True),
    Parameter("shape", VERTICES, None, unit="1", optional=True,
              doc="polygon [[x, y], ...] in [-L, L] x [0, H] replacing the funnel (L0, H1): "
                  "simple, with an edge on y = H (inlet) and one on y = 0 (outlet)"))

#: relative difference of alpha g from H / H1 that warns: the paper gives alpha and g to
#: 3-4 digits (g = 0.907: +-5.5e-4 relative), and its own set differs by 3.2e-5
SCALING_TOLERANCE = 1e-3


class GeometryError(ValueError):
    """A geometry that does not describe a closed crusher."""


class ScalingWarning(UserWarning):
    """alpha g differs from H / H1: the parameters do not follow the paper's scalings."""


def channel_height(wall_angle: float, H: float, L: float, L0: float) -> float:
    """H1 of the funnel whose walls meet the horizontal at ``wall_angle`` degrees.

    ``H2 = (L - L0) tan(angle)``, ``H1 = H - H2`` (to 12 significant digits);
    ParameterError naming the angle when there is no funnel (``L0 = L``) or
    it does not fit (``H2 >= H``), with the largest angle that fits.
    """
    if not 0 < wall_angle < 90:
        raise ParameterError(f"parameter wall_angle={wall_angle!r} must lie in (0, 90) degrees")
    if L0 >= L:
        raise ParameterError(f"wall_angle={wall_angle} needs a funnel, but L0={L0} = L={L} is a "
                             "straight channel; allowed: L0 < L")
    H2 = (L - L0) * math.tan(math.radians(wall_angle))
    if H2 >= H:
        largest = math.degrees(math.atan2(H, L - L0))
        raise ParameterError(
            f"wall_angle={wall_angle} degrees makes a funnel H2=(L - L0) tan(angle)={H2:.4g} "
            f"high, which does not fit in H={H}; allowed: wall_angle < {largest:.4f} degrees "
            f"for L={L}, L0={L0}")
    # 12 digits: 45 degrees gives the paper's H1 = 0.7 exactly (tan(pi/4) = 1 - 1.1e-16)
    return float(f"{H - H2:.12g}")


def check_scaling(alpha: float, g: float, H: float, H1: float, source: str) -> bool:
    """Warn (:class:`ScalingWarning`) when ``alpha g`` differs from ``H / H1``.

    ``source`` names what set H1 (the warning's text).  True when consistent
    to :data:`SCALING_TOLERANCE` (relative).
    """
    product, ratio = alpha * g, H / H1
    if abs(product - ratio) <= SCALING_TOLERANCE * ratio:
        return True
    warnings.warn(
        f"{source} sets H1={H1:.6g}, but alpha={alpha:g}, g={g:g} give alpha*g={product:.6g}, "
        f"which differs from H/H1={H:g}/{H1:.6g}={ratio:.6g} by "
        f"{100 * (product / ratio - 1):+.3g} %: the paper's scalings "
        "(docs/model.md section 2) need alpha*g = H/H1; rescale alpha or g (e.g. g = H/(H1*alpha) = "
        f"{ratio / alpha:.6g}) or accept parameters that are not the paper's scalings",
        ScalingWarning, stacklevel=3)
    return False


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
        try:
            H1 = channel_height(angle_deg, H, L, L0)
        except ParameterError as exc:
            raise GeometryError(str(exc)) from None
        return cls(H=H, L=L, L0=L0, H1=H1)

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
