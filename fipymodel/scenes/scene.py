"""A scene: geometry, equations, laws, parameters and numerics in one place.

Build one with keyword arguments (every parameter, its default, range, unit
and meaning is in ``fipymodel.scenes.parameters.PARAMETERS``, listed in
``help(Scene)`` and by ``fipymodel parameters``) or from a built-in scene::

    import fipymodel as fm
    scene = fm.scene("paper", n=50, lam=0.2)
    result = fm.solve(scene)          # an xarray.Dataset

Every value is validated on construction: an unknown name, a wrong type or a
value out of range raises :class:`~fipymodel.parameter.ParameterError` that
names the parameter, the value and what is allowed.
"""

from __future__ import annotations

import collections.abc
import dataclasses
import textwrap
from dataclasses import dataclass, field

from fipymodel.geometry.shapes import Funnel
from fipymodel.geometry.gridcheck import check_grid
from fipymodel.parameter import parameter_docs
from fipymodel.scenes.parameters import PARAMETERS, ParameterError

__all__ = ["Scene", "SCENES", "scene", "USER_CALLABLE"]

#: prefix of a Python callable's name in ``Scene.parameters()`` (and result attributes)
USER_CALLABLE = "user:"

_OPTIONAL_CALLABLE = collections.abc.Callable | None

#: the Scene's fields: name and description, one per PARAMETERS entry (its
#: default from the table), then the two Python callables
_SceneFields = dataclasses.make_dataclass(
    "_SceneFields",
    [("name", str, field(default="custom")), ("description", str, field(default=""))]
    + [(p.name, p.annotation, field(default=p.default)) for p in PARAMETERS.values()]
    + [("J_field", _OPTIONAL_CALLABLE, field(default=None, compare=False)),
       ("mask", _OPTIONAL_CALLABLE, field(default=None, compare=False))],
    frozen=True,
    namespace={"__module__": __name__,
               "__doc__": "The fields of Scene, generated from PARAMETERS."})


@dataclass(frozen=True)
class Scene(_SceneFields):
    """Everything a run needs.  Defaults are the paper's steady scene at n = 50.

    The parameters below (all but ``name``, ``description``, ``J_field`` and
    ``mask``) are generated from ``fipymodel.scenes.parameters.PARAMETERS``,
    which holds their defaults, ranges, units and meanings; ``fipymodel
    parameters`` prints the same table.  Checks that relate several
    parameters are made here: a cavity has no grinding, the exponential-width
    law needs lam > 0, eta_star >= eta0 for the exponential laws, snapshots
    <= t_end, dt_max >= dt, the shape (``L0 <= L``, ``H1 <= H``) and the grid:
    n must represent the funnel (``gridcheck.check_grid``), an n whose outlet
    is off by more than 1 % is refused with the nearest good n, unless
    ``allow_inexact_grid=True``; walls flatter than 45 degrees, wider at every
    n, warn (``InexactGridWarning``).

    Parameters
    ----------
    name : str, default 'custom'
        Name of the scene (built-in scenes: ``SCENES``).
    description : str, default ''
        One line on what the scene is.
    J_field : callable, optional
        ``J(x, y)``: fixes J when ``grinding='none'``.
    mask : callable, optional
        A predicate ``inside(x, y)`` that replaces the funnel shape.
    """

    def __post_init__(self):
        for name, parameter in PARAMETERS.items():
            object.__setattr__(self, name, parameter.check(getattr(self, name)))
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
        if any(t > self.t_end for t in self.snapshots):
            raise ParameterError(f"snapshots={self.snapshots} must lie in (0, t_end={self.t_end}]")
        object.__setattr__(self, "snapshots", tuple(sorted(self.snapshots)))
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


Scene.__doc__ = (Scene.__doc__.rstrip() + "\n"
                 + textwrap.indent(parameter_docs(PARAMETERS.values()), "    ") + "\n")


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
