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
import json
import math
import textwrap
import warnings
from dataclasses import dataclass, field

from fipymodel.geometry.polygon import Polygon
from fipymodel.geometry.shapes import Funnel, channel_height, check_scaling
from fipymodel.geometry.gridcheck import check_grid
from fipymodel.parameter import is_finite_number, named_numbers, parameter_docs
from fipymodel.scenes.dimensional import check_consistent, nondimensional
from fipymodel.scenes.fields import declared_fields, field_parameter
from fipymodel.scenes.parameters import PARAMETERS, ParameterError

__all__ = ["Scene", "SCENES", "SWITCHED_PARTS", "UnusedParameterWarning", "dimensional_scene",
           "scene", "USER_CALLABLE"]

#: prefix of a Python callable's name in ``Scene.parameters()`` (and result attributes)
USER_CALLABLE = "user:"

_OPTIONAL_CALLABLE = collections.abc.Callable | None

#: the Scene's fields: name and description, one per PARAMETERS entry (its
#: default from the table), then the two Python callables
_SceneFields = dataclasses.make_dataclass(
    "_SceneFields",
    [("name", str, field(default="custom")), ("description", str, field(default=""))]
    + [(p.name, p.annotation, field(default=p.default)) for p in PARAMETERS.values()]
    + [("user_parameters", tuple, field(default=())), ("dimensional", tuple, field(default=())),
       ("fields", tuple, field(default=()))]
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
    <= t_end, dt_max >= dt, the shape (``L0 <= L``, ``H1 <= H``; ``wall_angle``
    derives H1, ``shape`` replaces L0 and H1, each agreeing with a non-default
    value given with it; a shape that sets H1 warns ``ScalingWarning`` when
    alpha g differs from H/H1) and the grid:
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
    user_parameters : dict or tuple of (name, value) pairs, default ()
        Parameters a user law introduces (e.g. ``{"n_exp": 2.0}``): symbols of
        expression laws, sweepable like the others; stored as sorted pairs.
    fields : dict name -> table, default ()
        Declared fields, each with its balance (``scenes.fields``; docs/model.md
        section 12): ``{"c": {"source": "k*(J - 1) - r*c", "diffusivity": "D",
        "parameters": {"D": 0.01, "k": 0.5, "r": 0}}}``; a field's parameter is
        changed by its dotted name (``scene.replace(**{"c.D": 0.02})``).
    dimensional : dict or tuple of (name, value) pairs, default ()
        SI inputs (``scenes.dimensional.DIMENSIONAL_INPUTS``) the
        non-dimensional H, L, L0, H1, g, alpha, eta0, eta_star were computed
        from (``dimensional_scene``, a scene file's ``[dimensional]`` table);
        the scene's values must agree with them.
    J_field : callable, optional
        ``J(x, y)``: fixes J when ``grinding='none'``.
    mask : callable, optional
        A predicate ``inside(x, y)`` that replaces the funnel shape.
    """

    def __post_init__(self):
        for name, parameter in PARAMETERS.items():
            object.__setattr__(self, name, parameter.check(getattr(self, name)))
        object.__setattr__(self, "user_parameters", _checked_user_parameters(self.user_parameters))
        object.__setattr__(self, "fields", declared_fields(
            self.fields, taken=frozenset(PARAMETERS) | frozenset(self.user)))
        if self.dimensional:
            inputs = dict(self.dimensional)
            check_consistent(inputs, {name: getattr(self, name) for name in nondimensional(inputs)})
            object.__setattr__(self, "dimensional", tuple(sorted(inputs.items())))
        if self.domain == "cavity" and self.grinding != "none":
            raise ParameterError("a cavity has no inlet for fresh grains: use grinding='none' "
                                 f"(got grinding={self.grinding!r})")
        if self.linear_solver == "iterative" and self.domain == "cavity":
            raise ParameterError("linear_solver='iterative' cannot solve this scene "
                                 "(domain='cavity'): a closed domain's mean-pressure multiplier "
                                 "has no block in its preconditioner; allowed here: 'auto', "
                                 "'superlu', 'pardiso'")
        if self.viscosity == "exponential-width" and self.lam <= 0:
            raise ParameterError(f"lam={self.lam} must be > 0 for viscosity='exponential-width' "
                                 "(its lam -> 0 limit is viscosity='constant', eta = eta0)")
        if str(self.viscosity).startswith("exponential") and self.eta_star < self.eta0:
            raise ParameterError(
                f"eta_star={self.eta_star} is below eta0={self.eta0}: eta0 is the minimum "
                "viscosity (coarse grains) and eta_star the maximum (ground) in paper eq. 2.8; "
                "allowed: eta_star >= eta0 (pass a user viscosity law for a medium that thins)")
        if self.compressible:
            missing = [what for what, on in (
                ("domain='cavity'", self.domain == "cavity"),) if on]
            if missing:
                raise ParameterError(
                    f"compressible = true is not implemented with {', '.join(missing)}: a "
                    "compressible medium is solved by the coupled Newton solver (steady or "
                    "transient) or SIMPLE(C) (steady), with the flow, J and declared fields; "
                    "drop those, or compressible = false")
            if self.transient and self.solver in ("simple", "simplec"):
                raise ParameterError(
                    f"compressible = true with transient = true and solver={self.solver!r} is "
                    "not implemented: SIMPLE(C) solves a compressible medium's steady state "
                    "only; its transient is marched by the coupled Newton solver: use "
                    "solver='coupled'")
        if self.geometry == "axisymmetric" and self.domain == "cavity":
            raise ParameterError("domain='cavity' is a plane lid-driven box; it has no "
                                 "axisymmetric form: use geometry='plane'")
        if self.kappa > 0 and self.gamma <= 0:
            raise ParameterError(f"gamma={self.gamma} must be > 0 when kappa={self.kappa} > 0: "
                                 "the spin balance needs a spin-gradient viscosity")
        if self.time_tolerance is not None and not self.adaptive_dt:
            raise ParameterError(f"time_tolerance={self.time_tolerance} chooses the time steps, "
                                 "but adaptive_dt = false keeps dt fixed: drop one of them")
        if any(t > self.t_end for t in self.snapshots):
            raise ParameterError(f"snapshots={self.snapshots} must lie in (0, t_end={self.t_end}]")
        object.__setattr__(self, "snapshots", tuple(sorted(self.snapshots)))
        if self.transient and not self.adaptive_dt and self.t_end / self.dt > self.max_steps:
            raise ParameterError(
                f"a fixed step dt={self.dt:g} to t_end={self.t_end:g} takes "
                f"{self.t_end / self.dt:.3g} steps, above max_steps={self.max_steps}: use "
                "adaptive_dt = true, a larger dt or a smaller t_end, or raise max_steps")
        if self.dt_max < self.dt:
            raise ParameterError(f"dt_max={self.dt_max} is below dt={self.dt}: the largest "
                                 "time step must be at least the initial one; allowed: dt_max >= dt")
        for name in ("J_field", "mask"):
            value = getattr(self, name)
            if value is not None and not callable(value):
                raise ParameterError(f"{name}={value!r} must be a Python callable of (x, y) "
                                     "(fm.Scene(..., J_field=lambda x, y: ...)); it cannot be "
                                     "given as a number or in a scene file")
        self._check_shape()
        section = self.section  # validates the shape
        unused = self.unused_parameters()
        if unused:
            warnings.warn(UnusedParameterWarning(
                "; ".join(f"{name}={getattr(self, name)!r} has no effect: {why}"
                          for name, why in unused.items())), stacklevel=3)
        if self.mask is None:
            check_grid(section, self.n, allow_inexact=self.allow_inexact_grid)

    def _check_shape(self):
        """wall_angle derives H1; a polygon replaces L0 and H1 (a non-default value given
        with either must agree); H1 from a shape is checked against alpha g = H/H1."""
        given = [k for k in ("wall_angle", "shape", "mask") if getattr(self, k) is not None]
        if len(given) > 1:
            raise ParameterError(f"{' and '.join(given)} {'both' if len(given) == 2 else 'all'} "
                                 "describe the shape; give only one")
        if self.wall_angle is not None:
            source = f"wall_angle={self.wall_angle}"
            H1 = channel_height(self.wall_angle, self.H, self.L, self.L0)
            self._agrees("H1", H1, source)
            object.__setattr__(self, "H1", H1)
        elif self.shape is not None:
            source, polygon = "shape", Polygon(self.shape, H=self.H, L=self.L)
            H1 = polygon.H1
            self._agrees("L0", polygon.outlet_width / 2, source)
            self._agrees("H1", H1, source)
            # the scene (and a result's attributes) record what the shape sets
            object.__setattr__(self, "L0", polygon.outlet_width / 2)
            if H1 is not None:
                object.__setattr__(self, "H1", H1)
        else:
            return
        if H1 is not None:
            check_scaling(self.alpha, self.g, self.H, H1, source)

    def _agrees(self, name: str, value: float | None, source: str):
        """ParameterError unless ``name`` is at its default or equals ``value`` (1e-9 relative)."""
        given = getattr(self, name)
        if given == PARAMETERS[name].default or (
                value is not None and math.isclose(given, value, rel_tol=1e-9)):
            return
        gives = f"gives {name}={value:.12g}" if value is not None else f"has no {name}"
        raise ParameterError(f"{name}={given} disagrees with {source}, which {gives}; give one "
                             "of them, or equal values (to 1e-9 relative)")

    def unused_parameters(self) -> dict[str, str]:
        """The parameters set away from their defaults in a part the scene switches off,
        with the reason (``SWITCHED_PARTS``)."""
        out = {}
        for part, (active, kept, why) in SWITCHED_PARTS.items():
            if active(self):
                continue
            for name, parameter in PARAMETERS.items():
                if (parameter.used_by == part and name not in kept
                        and getattr(self, name) != parameter.default):
                    out[name] = why
        return out

    @property
    def section(self) -> Funnel | Polygon:
        """The shape of the section (plane; the half section x >= 0 of an axisymmetric
        crusher): the polygon ``shape`` when given, else the funnel of H, L, L0, H1."""
        if self.shape is not None:
            return Polygon(self.shape, H=self.H, L=self.L)
        return Funnel(H=self.H, L=self.L, L0=self.L0, H1=self.H1)

    @property
    def user(self) -> dict[str, float]:
        """The user parameters as a dict."""
        return dict(self.user_parameters)

    def replace(self, **changes) -> "Scene":
        """A copy with some values changed (validated); a user parameter's name
        changes that user parameter."""
        user = self.user
        for name in [k for k in changes if k in user]:
            user[name] = changes.pop(name)
        declared = {d.name: d for d in declared_fields(changes.pop("fields", self.fields))}
        for dotted in [k for k in changes if field_parameter(k)]:
            owner, short = field_parameter(dotted)
            if owner not in declared:
                raise ParameterError(f"{dotted}: no declared field {owner!r}; declared fields: "
                                     f"{', '.join(declared) or 'none'}")
            declared[owner] = declared[owner].with_parameter(short, changes.pop(dotted))
        changes["fields"] = tuple(declared.values())
        unknown = [k for k in changes if k not in {f.name for f in dataclasses.fields(self)}]
        if unknown:
            raise ParameterError(f"unknown parameter {unknown[0]!r}; known: "
                                 f"{', '.join(sorted(PARAMETERS))}"
                                 + (f"; user parameters: {', '.join(user)}" if user else "")
                                 + " (a law's own parameter is declared in user_parameters, "
                                   "or in a scene file's [parameters] table)")
        if "user_parameters" not in changes:
            changes["user_parameters"] = tuple(sorted(user.items()))
        if "H1" not in changes and changes.get("wall_angle", self.wall_angle) is not None:
            changes["H1"] = PARAMETERS["H1"].default      # derived again from wall_angle
        if changes.get("shape", self.shape) is not None:  # derived again from the shape
            changes.setdefault("H1", PARAMETERS["H1"].default)
            changes.setdefault("L0", PARAMETERS["L0"].default)
        return dataclasses.replace(self, **changes)

    def numbers(self) -> dict[str, float]:
        """Every numeric parameter by name, the user parameters included (the
        symbols an expression law may use)."""
        out = {name: float(getattr(self, name)) for name, p in PARAMETERS.items()
               if p.kind in (float, int) and getattr(self, name) is not None}
        out.update(self.user)
        return out

    def parameters(self) -> dict:
        """Every parameter by name, for attributes; a Python callable as ``user:NAME``."""
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if value is None and f.name in ("J_field", "mask"):
                value = "none"
            elif callable(value):
                value = USER_CALLABLE + getattr(value, "__name__", "anonymous")
            elif f.name in ("user_parameters", "dimensional"):
                value = json.dumps(dict(value)) if value else "none"
            elif f.name == "fields":
                value = json.dumps({d.name: d.table() for d in value}) if value else "none"
            elif f.name == "shape" and value is not None:
                value = json.dumps([list(v) for v in value])
            out[f.name] = value
        return out


#: parts of the model a switch turns off: (whether on, the parameters that stay used when
#: off, why the others do nothing), by the ``used_by`` of their parameters
SWITCHED_PARTS = {
    "microinertia": (lambda s: s.grinding != "none", ("grinding", "J0"),
                     "grinding = 'none' (no J equation; J = J0 in the viscosity)"),
    "spin": (lambda s: s.kappa > 0, ("kappa",), "kappa = 0 (no spin balance)"),
    "energy": (lambda s: s.energy, ("energy",), "energy = false (no energy balance)"),
    "compressible": (lambda s: s.compressible, ("compressible",),
                     "compressible = false (an incompressible medium)"),
    "transient": (lambda s: s.transient, ("transient",), "transient = false (a steady scene)"),
}


class UnusedParameterWarning(UserWarning):
    """A parameter was set in a part of the model that the scene switches off."""


#: names a user parameter may not take: the fields a law depends on, and coordinates
RESERVED_SYMBOLS = ("vx", "vy", "p", "J", "T", "omega", "x", "y", "t")


def _checked_user_parameters(value) -> tuple:
    """``value`` (a dict or pairs) as sorted (name, float) pairs, or ParameterError."""
    out = {}
    for name, number in named_numbers(value, f"user_parameters={value!r}"):
        if not (isinstance(name, str) and name.isidentifier()) or name.startswith("_"):
            raise ParameterError(f"user parameter name {name!r} must be a Python identifier "
                                 "not starting with '_' (a symbol of a law)")
        if name in PARAMETERS or name in RESERVED_SYMBOLS or name in ("name", "description"):
            raise ParameterError(f"user parameter {name!r} clashes with "
                                 + ("the scene parameter of that name" if name in PARAMETERS
                                    else "a field or coordinate symbol of the laws")
                                 + "; choose another name")
        if not is_finite_number(number):
            raise ParameterError(f"user parameter {name}={number!r} must be a finite number")
        out[name] = float(number)
    return tuple(sorted(out.items()))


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
        Scene(name="channel-micropolar", L0=0.5, H1=1.0, viscosity="constant", grinding="none",
              inertia=False, eta0=1.0, kappa=1.0, gamma=1.0 / 24.0, spin_inlet="zero-gradient",
              description="straight channel, constant eta0 = 1, Stokes, micropolar with "
                          "kappa = 1, gamma = 1/24 (N L = 3): Eringen's exact channel solution"),
        Scene(name="paper-micropolar", kappa=0.01, gamma=9e-6, s=4e-6,
              description="paper scene as a micropolar medium: vortex viscosity kappa = eta0 = "
                          "0.01, micropolar length sqrt(gamma/kappa) = 0.03 H (six 5 mm grains "
                          "in a 1 m crusher), spin inertia s = J*/H^2 = 4e-6 (a 2 mm radius of "
                          "gyration in a 1 m crusher)"),
        Scene(name="channel-thermal", L0=0.5, H1=1.0, viscosity="constant", grinding="none",
              inertia=False, eta0=1.0, energy=True, thermal_inlet="zero-gradient",
              description="straight channel, constant eta0 = 1, Stokes, heated by its "
                          "dissipation (Pe = 100, Ec = 1, beta = 0): T = Pe Ec S^2 (L^4 - x^4) "
                          "/ (12 eta) exactly"),
        Scene(name="paper-thermal", energy=True, Pe=1e3, Ec=1.35e-3, beta=1.0,
              description="paper scene heated by its dissipation: Pe = 1e3 (mixing "
                          "diffusivity), Ec = U0^2 / (c dT) = 1.35e-3 (U0 = 3.3 m/s, c = 800 "
                          "J/(kg K), dT = 10 K), beta = 1 (eta falls by e per 10 K)"),
        Scene(name="funnel-newtonian", viscosity="constant", grinding="none", inertia=False,
              eta0=1.0, description="funnel, constant viscosity eta0 = 1, Stokes, no grinding"),
        Scene(name="pipe", geometry="axisymmetric", L0=0.5, H1=1.0, viscosity="constant",
              grinding="none", inertia=False, eta0=1.0,
              description="straight pipe of radius L, constant viscosity, Stokes: "
                          "Hagen-Poiseuille flow vy = -S (L^2 - r^2) / (4 eta)"),
        Scene(name="pipe-thermal", geometry="axisymmetric", L0=0.5, H1=1.0,
              viscosity="constant", grinding="none", inertia=False, eta0=1.0, energy=True,
              thermal_inlet="zero-gradient",
              description="straight pipe of radius L heated by its dissipation (Pe = 100, "
                          "Ec = 1, beta = 0): T = Pe Ec S^2 (L^4 - r^4) / (64 eta) exactly"),
        Scene(name="pipe-micropolar", geometry="axisymmetric", L0=0.5, H1=1.0,
              viscosity="constant", grinding="none", inertia=False, eta0=1.0, kappa=1.0,
              gamma=1.0 / 24.0, spin_inlet="zero-gradient",
              description="round pipe, constant eta0 = 1, Stokes, micropolar with kappa = 1, "
                          "gamma = 1/24 (N R = 3): the micropolar Hagen-Poiseuille flow "
                          "(modified Bessel functions I0, I1) exactly"),
        Scene(name="cone-crusher", geometry="axisymmetric",
              description="the paper's funnel section revolved about its axis: a conical "
                          "crusher of radius L, outlet radius L0, the paper's laws and "
                          "calibrated eta0 = 0.01, eta_star = 0.1"),
        Scene(name="cone-crusher-startup", geometry="axisymmetric", transient=True,
              t_end=120.0, snapshots=(0.00105, 0.0525, 0.105, 105.0, 120.0),
              description="transient start-up of the conical crusher from empty, at the "
                          "paper scene's snapshot times"),
        Scene(name="paper-compressible", compressible=True, K=100.0, delta=0.2,
              description="paper scene as a compressible medium: compaction modulus K = 100 "
                          "(a loose crushed rock, 5 MPa, under the 11 kPa of a 1 m crusher), "
                          "packing gain delta = 0.2 (ground grains pack 20 % denser)"),
        Scene(name="paper-compressible-startup", compressible=True, K=100.0, delta=0.2,
              transient=True, t_end=120.0, snapshots=(0.00105, 0.0525, 0.105, 105.0, 120.0),
              description="transient start-up of paper-compressible from the empty crusher "
                          "(K = 100, delta = 0.2), at paper-startup's snapshot times"),
        Scene(name="channel-compressible", L=0.1, L0=0.1, H1=1.0, viscosity="constant",
              grinding="none", inertia=False, eta0=1.0, p0=1.0, n=200, compressible=True,
              K=0.5, delta=0.0,
              description="slender channel (L/H = 0.1), Stokes, strongly compressible "
                          "(K = 0.5, density e^2 at the inlet): the lubrication law "
                          "m = rho (2 L^3 / (3 eta)) (dp/dy + rho g) along y"),
        Scene(name="cavity", domain="cavity", L0=0.5, H1=1.0, g=0.0, viscosity="constant",
              grinding="none", eta0=0.01, n=64,
              description="lid-driven unit square, lid speed 1 in +x, Re = 1/eta0 = 100"),
    ]
}


def dimensional_scene(base: str = "paper", *, inputs: dict, **changes) -> Scene:
    """A built-in scene with H, L, L0, H1, g, alpha, eta0, eta_star computed from
    SI ``inputs`` (``scenes.dimensional``); the scene keeps the inputs."""
    return scene(base, **nondimensional(inputs), dimensional=tuple(inputs.items()), **changes)


def scene(name: str = "paper", /, **changes) -> Scene:
    """A built-in scene, optionally with some values changed."""
    if name not in SCENES:
        raise ParameterError(f"unknown scene {name!r}; built-in scenes: {', '.join(SCENES)}")
    return SCENES[name].replace(**changes)
