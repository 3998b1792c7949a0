"""Every scene parameter: its default, type, allowed range, unit, meaning and user.

:data:`PARAMETERS` is the one table of the scene's parameters.  The
:class:`~fipymodel.scenes.scene.Scene` fields and their defaults, the
``Scene`` docstring, ``fipymodel parameters``, ``--set`` parsing, scene files,
the result attributes and the validation of every value all come from it.
Names follow MODEL.md; every quantity there is dimensionless (unit "1").
A check that relates several parameters lives in ``Scene.__post_init__``.
"""

from __future__ import annotations

import dataclasses

from fipymodel.parameter import FLOATS, Parameter, ParameterError

__all__ = ["Parameter", "PARAMETERS", "ParameterError", "CALLABLE_OK", "lookup", "validate",
           "parse_value"]


def _number(name, kind, default, low, high, doc, low_open=False) -> Parameter:
    return Parameter(name, kind, default, low=low, high=high, low_open=low_open, unit="1", doc=doc)


def _switch(name, default, doc) -> Parameter:
    return Parameter(name, bool, default, doc=doc)


def _choice(name, allowed, default, doc, callable_ok=False) -> Parameter:
    return Parameter(name, allowed, default, doc=doc, callable_ok=callable_ok)


def _used_by(user: str, *parameters: Parameter) -> list[Parameter]:
    return [dataclasses.replace(p, used_by=user) for p in parameters]


PARAMETERS: dict[str, Parameter] = {p.name: p for p in [
    # the flow: mass and momentum balance (MODEL.md sections 2 and 4)
    *_used_by(
        "flow",
        _number("g", float, 0.907, 0.0, 1e3, "gravity, acting in -y"),
        _number("p0", float, 0.0, 0.0, 1e3, "pressure on the inlet (outlet: 0)"),
        _switch("inertia", True, "include (v . grad) v (false: Stokes)"),
        _choice("domain", ("crusher", "cavity"), "crusher",
                "crusher: inlet p0 on top, outlet p = 0 at the bottom; cavity: closed box, "
                "lid moving +x")),
    # the viscosity law eta(J) of the flow (MODEL.md section 5)
    *_used_by(
        "viscosity",
        _choice("viscosity", ("exponential", "exponential-width", "constant", "constant-star"),
                "exponential", "viscosity law eta(J)", callable_ok=True),
        _number("eta0", float, 0.01, 0.0, 1e6, "minimum viscosity (coarse grains)", low_open=True),
        _number("eta_star", float, 0.1, 0.0, 1e9,
                "maximum viscosity (ground, J = 1); not in the paper: chosen by the calibration "
                "study studies/calibrate_viscosity.py", low_open=True),
        _number("lam", float, 0.125, 0.0, 1e2,
                "lambda of the viscosity law: decay rate (exponential) or J-width "
                "(exponential-width)")),
    # the microinertia balance (MODEL.md section 2)
    *_used_by(
        "microinertia",
        _choice("grinding", ("compression-only", "literal", "none"), "compression-only",
                "production law of J ('none': no J equation)", callable_ok=True),
        _number("alpha", float, 1.575, 0.0, 1e8, "grinding rate in chi = -alpha p (J - 1)"),
        _number("J0", float, 20.0, 1.0, 1e8, "microinertia of the inflowing grains (J* = 1)"),
        _choice("scheme", ("upwind", "tvd"), "upwind", "convection scheme of the J equation")),
    # the shape (MODEL.md section 3; the defaults have 45 degree walls)
    *_used_by(
        "geometry",
        _number("H", float, 1.0, 0.0, 1e3, "total height", low_open=True),
        _number("L", float, 0.5, 0.0, 1e3, "half-width of the channel", low_open=True),
        _number("L0", float, 0.2, 0.0, 1e3, "outlet half-width (L0 = L: straight channel)",
                low_open=True),
        _number("H1", float, 0.7, 0.0, 1e3, "height of the straight channel", low_open=True)),
    # the grid
    *_used_by(
        "grid",
        _number("n", int, 50, 4, 4000, "cells per unit length (h = 1/n; paper: 200)"),
        _switch("allow_inexact_grid", False,
                "run a grid that misrepresents the funnel (outlet off by more than 1 % of 2 L0 "
                "from the best at its spacing, or the funnel or channel under 2 cells high); "
                "recorded in the result with outlet_width_represented")),
    # the steady solve
    *_used_by(
        "solver",
        _choice("solver", ("coupled", "simplec", "simple"), "coupled", "steady solver"),
        _number("tolerance", float, 1e-8, 0.0, 0.1, "relative residual tolerance", low_open=True),
        _number("max_iterations", int, 200, 1, 10**7, "iteration limit of the steady solver")),
    *_used_by(
        "newton",
        _choice("linear_solver", ("auto", "superlu", "pardiso"), "auto",
                "sparse direct solver of the coupled solver (auto: pardiso if installed)"),
        _choice("jacobian", ("auto", "full", "compact"), "auto",
                "Newton Jacobian of the coupled solver: full Rhie-Chow flux, or its 5-point "
                "pressure part only (less LU memory, more iterations, same answer); auto: "
                "compact above 300,000 flow unknowns (n > ~330)"),
        _switch("continuation", True,
                "retry a coupled steady solve that diverged from a cold start from a "
                "pseudo-transient start (implicit-Euler steps of growing dt)"),
        _switch("grid_sequencing", True, "start the coupled solver from coarser-grid solutions")),
    *_used_by(
        "simple",
        _number("relax_velocity", float, 0.9, 0.0, 0.999, "SIMPLE velocity relaxation",
                low_open=True),
        _number("relax_pressure", float, 0.2, 0.0, 1.0, "SIMPLE pressure relaxation",
                low_open=True)),
    # the time march
    *_used_by(
        "transient",
        _switch("transient", False, "march in time instead of solving the steady state"),
        _number("dt", float, 0.001, 0.0, 1e6, "(initial) time step", low_open=True),
        _number("t_end", float, 105.0, 0.0, 1e9, "final time of a transient run", low_open=True),
        _switch("adaptive_dt", True, "grow dt while the fields settle"),
        _number("dt_max", float, 10.0, 0.0, 1e9, "largest adaptive time step (>= dt)",
                low_open=True),
        _choice("initial", ("empty", "filled"), "empty",
                "initial state: v = 0 and J = 0 (empty) or J = J0"),
        _number("snapshots", FLOATS, (), 0.0, 1e9,
                "times at which the fields are kept, each <= t_end (none: t_end only; "
                "--set snapshots=0.1,1,105)", low_open=True)),
]}

#: parameters that also accept a user callable
CALLABLE_OK = frozenset(name for name, p in PARAMETERS.items() if p.callable_ok)


def lookup(name: str) -> Parameter:
    """The table entry of ``name``; ParameterError naming the known ones if none."""
    if name not in PARAMETERS:
        raise ParameterError(f"unknown parameter {name!r}; known: {', '.join(sorted(PARAMETERS))}")
    return PARAMETERS[name]


def parse_value(name: str, text: str):
    """A ``--set NAME=VALUE`` string converted to the parameter's type and checked."""
    return lookup(name).parse(text)


def validate(name: str, value):
    """``value`` checked against the table entry of ``name``."""
    return lookup(name).check(value)
