"""A scene: geometry, equations, laws, parameters and numerics in one place.

Build one with keyword arguments (every default documented below and in
``fipymodel.parameters.PARAMETERS``) or from a built-in scene::

    import fipymodel as fm
    scene = fm.scene("paper", n=50, lam=0.2)
    result = fm.solve(scene)          # an xarray.Dataset

Every value is validated on construction: an unknown name, a wrong type or a
value out of range raises :class:`~fipymodel.parameters.ParameterError` that
names the parameter, the value and what is allowed.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Callable

from .geometry import Funnel
from .gridcheck import check_grid
from .parameters import PARAMETERS, ParameterError, validate

__all__ = ["Scene", "SCENES", "scene", "USER_CALLABLE"]

#: prefix of a Python callable's name in ``Scene.parameters()`` (and result attributes)
USER_CALLABLE = "user:"


@dataclass(frozen=True)
class Scene:
    """Everything a run needs.  Defaults are the paper's steady scene at n = 50.

    Physics: ``g = 0.907``, ``alpha = 1.575``, ``J0 = 20``, ``eta0 = 0.01``,
    ``eta_star = 0.1`` (not in the paper: chosen by the calibration study
    ``studies/calibrate_viscosity.py``, see the README), ``lam = 0.125``,
    ``p0 = 0``.  Geometry: ``H = 1``, ``L = 0.5``, ``L0 = 0.2``, ``H1 = 0.7``
    (45 degree walls).  Equations: inertia on, exponential viscosity,
    compression-only grinding, upwind J convection.  Numerics: the coupled
    Newton solver to relative residuals of 1e-8.

    ``J_field`` (a function ``J(x, y)``) fixes J when ``grinding='none'``;
    ``mask`` (a predicate ``inside(x, y)``) replaces the funnel shape.

    The grid n must represent the funnel (``gridcheck.check_grid``): an n
    whose outlet is off by more than 1 % is refused with the nearest good n,
    unless ``allow_inexact_grid=True``; walls flatter than 45 degrees, wider
    at every n, warn (``InexactGridWarning``).
    """

    name: str = "custom"
    description: str = ""
    # physics
    g: float = 0.907
    alpha: float = 1.575
    J0: float = 20.0
    eta0: float = 0.01
    eta_star: float = 0.1
    lam: float = 0.125
    p0: float = 0.0
    # geometry and grid
    H: float = 1.0
    L: float = 0.5
    L0: float = 0.2
    H1: float = 0.7
    n: int = 50
    allow_inexact_grid: bool = False
    domain: str = "crusher"
    # equations and laws
    inertia: bool = True
    viscosity: str | Callable = "exponential"
    grinding: str | Callable = "compression-only"
    scheme: str = "upwind"
    # numerics
    solver: str = "coupled"
    linear_solver: str = "auto"
    jacobian: str = "auto"
    continuation: bool = True
    grid_sequencing: bool = True
    tolerance: float = 1e-8
    max_iterations: int = 200
    relax_velocity: float = 0.9
    relax_pressure: float = 0.2
    # transient
    transient: bool = False
    dt: float = 0.001
    t_end: float = 105.0
    adaptive_dt: bool = True
    dt_max: float = 10.0
    initial: str = "empty"
    snapshots: tuple = ()
    # advanced
    J_field: Callable | None = field(default=None, compare=False)
    mask: Callable | None = field(default=None, compare=False)

    def __post_init__(self):
        for name in PARAMETERS:
            value = validate(name, getattr(self, name))
            object.__setattr__(self, name, value)
        if self.domain == "cavity" and self.grinding != "none":
            raise ParameterError("a cavity has no inlet for fresh grains: use grinding='none' "
                                 f"(got grinding={self.grinding!r})")
        if self.viscosity == "exponential-width" and self.lam <= 0:
            raise ParameterError(f"lam={self.lam} must be > 0 for viscosity='exponential-width' "
                                 "(its lam -> 0 limit is viscosity='constant', eta = eta0)")
        if str(self.viscosity).startswith("exponential") and self.eta_star < self.eta0:
            raise ParameterError(
                f"eta_star={self.eta_star} is below eta0={self.eta0}: eta0 is the minimum "
                "viscosity (coarse grains) and eta_star the maximum (ground) in paper eq. 2.8; "
                "allowed: eta_star >= eta0 (pass a user viscosity law for a medium that thins)")
        snaps = tuple(float(t) for t in self.snapshots)
        if any(not (0 < t <= self.t_end) for t in snaps):
            raise ParameterError(f"snapshots={snaps} must lie in (0, t_end={self.t_end}]")
        object.__setattr__(self, "snapshots", tuple(sorted(snaps)))
        if self.dt_max < self.dt:
            raise ParameterError(f"dt_max={self.dt_max} is below dt={self.dt}: the largest "
                                 "time step must be at least the initial one; allowed: dt_max >= dt")
        geometry = self.geometry  # validates the shape
        if self.mask is None:
            check_grid(geometry, self.n, allow_inexact=self.allow_inexact_grid)

    @property
    def geometry(self) -> Funnel:
        return Funnel(H=self.H, L=self.L, L0=self.L0, H1=self.H1)

    def replace(self, **changes) -> "Scene":
        """A copy with some values changed (validated)."""
        unknown = [k for k in changes if k not in {f.name for f in dataclasses.fields(self)}]
        if unknown:
            raise ParameterError(f"unknown parameter {unknown[0]!r}; known: "
                                 f"{', '.join(sorted(PARAMETERS))}")
        return dataclasses.replace(self, **changes)

    def parameters(self) -> dict:
        """Every parameter by name, for attributes; a Python callable as ``user:NAME``."""
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if value is None and f.name in ("J_field", "mask"):
                value = "none"
            elif callable(value):
                value = USER_CALLABLE + getattr(value, "__name__", "anonymous")
            out[f.name] = value
        return out


SCENES: dict[str, Scene] = {
    s.name: s for s in [
        Scene(name="paper",
              description="steady funnel, exponential viscosity, grinding, inertia "
                          "(paper eqs. 2.8, 3.1; calibrated eta0=0.01, eta_star=0.1)"),
        Scene(name="paper-width", viscosity="exponential-width", eta0=0.1, eta_star=0.3,
              description="paper with lam read as a J-width, exp(-(J-1)/lam); calibrated "
                          "eta0=0.1, eta_star=0.3: larger lam grinds more (statement 7)"),
        Scene(name="paper-startup", transient=True, t_end=120.0,
              snapshots=(0.00105, 0.0525, 0.105, 105.0, 120.0),
              description="transient start-up from the empty crusher, paper's snapshot times "
                          "and t = 120, so that statement 8 compares two late snapshots "
                          "(105 and 120, about 15 transit times H / max|vy| apart)"),
        Scene(name="channel", L0=0.5, H1=1.0, viscosity="constant", grinding="none",
              inertia=False, eta0=1.0,
              description="straight channel, constant viscosity: plane Poiseuille flow"),
        Scene(name="funnel-newtonian", viscosity="constant", grinding="none", inertia=False,
              eta0=1.0, description="funnel, constant viscosity eta0 = 1, Stokes, no grinding"),
        Scene(name="cavity", domain="cavity", L0=0.5, H1=1.0, g=0.0, viscosity="constant",
              grinding="none", eta0=0.01, n=64,
              description="lid-driven unit square, lid speed 1 in +x, Re = 1/eta0 = 100"),
    ]
}


def scene(name: str = "paper", **changes) -> Scene:
    """A built-in scene, optionally with some values changed."""
    if name not in SCENES:
        raise ParameterError(f"unknown scene {name!r}; built-in scenes: {', '.join(SCENES)}")
    return SCENES[name].replace(**changes)
