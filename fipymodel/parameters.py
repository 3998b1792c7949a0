"""Every scene parameter: its default, type, allowed range and meaning.

This table is the single source for validation (``--set``, scene files,
keyword arguments), for the CLI help and for the result attributes.  Names
follow MODEL.md.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

__all__ = ["Parameter", "PARAMETERS", "ParameterError", "validate", "parse_value"]


class ParameterError(ValueError):
    """A parameter name, type or value that is not allowed."""


@dataclass(frozen=True)
class Parameter:
    name: str
    kind: type | tuple          # float, int, bool, or a tuple of allowed strings
    low: float | None = None
    high: float | None = None
    low_open: bool = False      # True: value must be > low
    doc: str = ""

    def describe_range(self) -> str:
        if isinstance(self.kind, tuple):
            return "one of " + ", ".join(self.kind)
        if self.kind is bool:
            return "true or false"
        lo = "-inf" if self.low is None else repr(self.low)
        hi = "inf" if self.high is None else repr(self.high)
        return f"{'(' if self.low_open else '['}{lo}, {hi}]"

    def check(self, value):
        """Return ``value`` converted to this parameter's type, or raise."""
        if isinstance(self.kind, tuple):
            if callable(value) and self.name in CALLABLE_OK:
                return value
            if not isinstance(value, str) or value not in self.kind:
                raise ParameterError(f"parameter {self.name}={value!r} is not allowed; "
                                     f"allowed: {self.describe_range()}")
            return value
        if self.kind is bool:
            if isinstance(value, (bool, np.bool_)):
                return bool(value)
            raise ParameterError(f"parameter {self.name}={value!r} must be true or false")
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
            raise ParameterError(f"parameter {self.name}={value!r} must be a number "
                                 f"in {self.describe_range()}")
        value = int(value) if isinstance(value, numbers.Integral) else float(value)
        if isinstance(value, float) and not math.isfinite(value):
            raise ParameterError(f"parameter {self.name}={value!r} must be finite; "
                                 f"allowed range {self.describe_range()}")
        if self.kind is int:
            if int(value) != value:
                raise ParameterError(f"parameter {self.name}={value!r} must be an integer "
                                     f"in {self.describe_range()}")
            value = int(value)
        elif isinstance(value, int):
            value = float(value) if abs(value) < 1e300 else (math.inf if value > 0 else -math.inf)
        too_low = self.low is not None and (value <= self.low if self.low_open else value < self.low)
        too_high = self.high is not None and value > self.high
        if too_low or too_high:
            raise ParameterError(f"parameter {self.name}={value!r} is out of range; "
                                 f"allowed: {self.describe_range()}")
        return value


#: parameters that also accept a user callable
CALLABLE_OK = {"viscosity", "grinding"}

_P = Parameter
PARAMETERS: dict[str, Parameter] = {p.name: p for p in [
    # physics (MODEL.md sections 2 and 5)
    _P("g", float, 0.0, 1e3, doc="gravity, acting in -y"),
    _P("alpha", float, 0.0, 1e8, doc="grinding rate in chi = -alpha p (J - 1)"),
    _P("J0", float, 1.0, 1e8, doc="microinertia of the inflowing grains (J* = 1)"),
    _P("eta0", float, 0.0, 1e6, low_open=True, doc="minimum viscosity (coarse grains)"),
    _P("eta_star", float, 0.0, 1e9, low_open=True, doc="maximum viscosity (ground, J = 1)"),
    _P("lam", float, 0.0, 1e2, doc="lambda of the viscosity law: decay rate (exponential) or J-width (exponential-width)"),
    _P("p0", float, 0.0, 1e3, doc="pressure on the inlet (outlet: 0)"),
    # geometry (MODEL.md section 3)
    _P("L0", float, 0.0, 1e3, low_open=True, doc="outlet half-width (L0 = L: straight channel)"),
    _P("H1", float, 0.0, 1e3, low_open=True, doc="height of the straight channel"),
    _P("L", float, 0.0, 1e3, low_open=True, doc="half-width of the channel"),
    _P("H", float, 0.0, 1e3, low_open=True, doc="total height"),
    _P("n", int, 4, 4000, doc="cells per unit length (h = 1/n; paper: 200)"),
    _P("allow_inexact_grid", bool,
       doc="run a grid that misrepresents the funnel (outlet off by more than 1 % of 2 L0 "
           "from the best at its spacing, or the funnel or channel under 2 cells high); "
           "recorded in the result with outlet_width_represented"),
    _P("domain", ("crusher", "cavity"),
       doc="crusher: inlet p0 on top, outlet p = 0 at the bottom; cavity: closed box, lid moving +x"),
    # which equations and laws
    _P("inertia", bool, doc="include (v . grad) v (false: Stokes)"),
    _P("viscosity", ("exponential", "exponential-width", "constant", "constant-star"),
       doc="viscosity law eta(J)"),
    _P("grinding", ("compression-only", "literal", "none"),
       doc="production law of J ('none': no J equation)"),
    _P("scheme", ("upwind", "tvd"), doc="convection scheme of the J equation"),
    # numerics
    _P("solver", ("coupled", "simplec", "simple"), doc="steady solver"),
    _P("linear_solver", ("auto", "superlu", "pardiso"),
       doc="sparse direct solver of the coupled solver (auto: pardiso if installed)"),
    _P("jacobian", ("auto", "full", "compact"),
       doc="Newton Jacobian of the coupled solver: full Rhie-Chow flux, or its 5-point "
           "pressure part only (less LU memory, more iterations, same answer); auto: compact "
           "above 300,000 flow unknowns (n > ~330)"),
    _P("continuation", bool,
       doc="retry a coupled steady solve that diverged from a cold start from a "
           "pseudo-transient start (implicit-Euler steps of growing dt)"),
    _P("grid_sequencing", bool, doc="start the coupled solver from coarser-grid solutions"),
    _P("tolerance", float, 0.0, 0.1, low_open=True, doc="relative residual tolerance"),
    _P("max_iterations", int, 1, 10**7, doc="iteration limit of the steady solver"),
    _P("relax_velocity", float, 0.0, 0.999, low_open=True, doc="SIMPLE velocity relaxation"),
    _P("relax_pressure", float, 0.0, 1.0, low_open=True, doc="SIMPLE pressure relaxation"),
    # transient
    _P("transient", bool, doc="march in time instead of solving the steady state"),
    _P("dt", float, 0.0, 1e6, low_open=True, doc="(initial) time step"),
    _P("t_end", float, 0.0, 1e9, low_open=True, doc="final time of a transient run"),
    _P("adaptive_dt", bool, doc="grow dt while the fields settle"),
    _P("dt_max", float, 0.0, 1e9, low_open=True, doc="largest adaptive time step"),
    _P("initial", ("empty", "filled"), doc="initial state: v = 0 and J = 0 (empty) or J = J0"),
]}


def parse_value(name: str, text: str):
    """Convert a ``--set NAME=VALUE`` string to the parameter's type."""
    if name not in PARAMETERS and name != "snapshots":
        raise ParameterError(f"unknown parameter {name!r}; known: {', '.join(sorted(PARAMETERS))}")
    if name == "snapshots":
        try:
            return tuple(float(v) for v in text.split(",") if v.strip())
        except ValueError:
            raise ParameterError(f"snapshots={text!r} must be comma-separated times") from None
    kind = PARAMETERS[name].kind
    if kind is bool:
        low = text.strip().lower()
        if low in ("true", "1", "yes", "on"):
            return True
        if low in ("false", "0", "no", "off"):
            return False
        raise ParameterError(f"parameter {name}={text!r} must be true or false")
    if isinstance(kind, tuple):
        return text
    try:
        value = float(text)
    except ValueError:
        raise ParameterError(f"parameter {name}={text!r} must be a number in "
                             f"{PARAMETERS[name].describe_range()}") from None
    if not math.isfinite(value):
        raise ParameterError(f"parameter {name}={value!r} must be finite; allowed range "
                             f"{PARAMETERS[name].describe_range()}")
    return int(value) if kind is int and value == int(value) else value


def validate(name: str, value):
    if name not in PARAMETERS:
        raise ParameterError(f"unknown parameter {name!r}; known: {', '.join(sorted(PARAMETERS))}")
    return PARAMETERS[name].check(value)
