"""Every scene parameter: its default, type, allowed range, unit, meaning and user.

:data:`PARAMETERS` is the one table of the scene's parameters.  The
:class:`~fipymodel.scenes.scene.Scene` fields and their defaults, the
``Scene`` docstring, ``fipymodel parameters``, ``--set`` parsing, scene files,
the result attributes and the validation of every value all come from it.

Each entry is declared once, as data the modules that use it check their
values with (the same :class:`~fipymodel.parameter.Parameter`); a scene
imports no balance or solver, so the tables of the balances and solvers live
in ``fipymodel.parameter_tables``, below both.  The table only collects the
declarations, in this order (the order of the Scene's fields):

* the flow balance and its viscosity law (``parameter_tables.balances.FLOW_PARAMETERS``,
  which is ``FlowBalance.parameters``),
* the microinertia, spin and energy balances (``MICROINERTIA_PARAMETERS``,
  ``SPIN_PARAMETERS``, ``ENERGY_PARAMETERS``, likewise),
* the shape (``geometry.shapes.GEOMETRY_PARAMETERS``) and the grid
  (``geometry.gridcheck.GRID_PARAMETERS``),
* the steady solve (``parameter_tables.solvers.STEADY_PARAMETERS``, with the
  backend that ``solvers.linear`` checks), SIMPLE (``SIMPLE_PARAMETERS``) and
  the time march (``TRANSIENT_PARAMETERS``).

Names follow docs/model.md; every quantity there is dimensionless (unit "1").
A check that relates several parameters lives in ``Scene.__post_init__``.
"""

from __future__ import annotations

from fipymodel.geometry.gridcheck import GRID_PARAMETERS
from fipymodel.geometry.shapes import GEOMETRY_PARAMETERS
from fipymodel.parameter import Parameter, ParameterError
from fipymodel.parameter_tables.balances import (COMPRESSIBLE_PARAMETERS, ENERGY_PARAMETERS,
                                                 FLOW_PARAMETERS, MICROINERTIA_PARAMETERS,
                                                 SPIN_PARAMETERS)
from fipymodel.parameter_tables.solvers import (SIMPLE_PARAMETERS, STEADY_PARAMETERS,
                                                TRANSIENT_PARAMETERS)

__all__ = ["Parameter", "PARAMETERS", "ParameterError", "CALLABLE_OK", "DECLARATIONS", "lookup",
           "validate", "parse_value"]

#: the declarations the table collects, in the order of the Scene's fields
DECLARATIONS: tuple[tuple[Parameter, ...], ...] = (
    FLOW_PARAMETERS, MICROINERTIA_PARAMETERS, SPIN_PARAMETERS, ENERGY_PARAMETERS,
    COMPRESSIBLE_PARAMETERS, GEOMETRY_PARAMETERS, GRID_PARAMETERS, STEADY_PARAMETERS, SIMPLE_PARAMETERS,
    TRANSIENT_PARAMETERS)


def _collect(declarations) -> dict[str, Parameter]:
    """One table of ``declarations``; ParameterError if two declare the same name."""
    table: dict[str, Parameter] = {}
    for parameter in (p for group in declarations for p in group):
        if parameter.name in table:
            raise ParameterError(f"parameter {parameter.name!r} is declared twice (used by "
                                 f"{table[parameter.name].used_by} and {parameter.used_by})")
        table[parameter.name] = parameter
    return table


PARAMETERS: dict[str, Parameter] = _collect(DECLARATIONS)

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
