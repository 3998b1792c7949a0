"""A law text also written in numpy, so that a built-in law binds without sympy.

Parsing a law text and differentiating it (:mod:`fipymodel.laws.parsing`,
:mod:`fipymodel.laws.expression`) needs sympy: about 0.5 s for its import and
the parse, more than the rest of a small run's set-up.  A built-in law's text
is fixed, so its value and derivatives can be written once in numpy beside it
(``VISCOSITY_FORMS``, ``PRODUCTION_FORMS``), in the order of operations the
compiled text has, so that both give the same floats (the tests compare them
on random fields and parameters).

A :class:`NumpyForm` serves only where the parsed text would give a law of
all the form's fields with no error: :meth:`NumpyForm.fits` says so from the
parameter values (each finite and 0 or within [1e-100, 1e100], so that no
part of the law or its derivatives leaves the floats, and ``keeps`` true:
no field drops out, e.g. J at lam = 0).  Elsewhere the text is parsed as
before, with its exact checks and its error messages.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Mapping

__all__ = ["NumpyForm", "ORDINARY_RANGE"]

#: the magnitudes of parameter values a form takes (besides 0): products of up to three
#: of them stay within floats, as the parsed path's checks require
ORDINARY_RANGE = (1e-100, 1e100)


@dataclass(frozen=True)
class NumpyForm:
    """The numpy value and derivatives of one law text.

    ``fields`` are the fields the text contains and ``parameters`` the
    parameters, sorted by name: ``value(*fields, *parameters)`` is the law and
    ``derivatives[f](*fields, *parameters)`` its derivative with respect to the
    field ``f``.  ``keeps(*parameters)`` is true when every field stays in the
    law at these values (exactly, as the parsed text decides it); a form of no
    fields is a constant, the value of its one parameter.
    """

    fields: tuple[str, ...]
    parameters: tuple[str, ...]
    value: Callable
    derivatives: Mapping[str, Callable] = field(default_factory=dict)
    keeps: Callable[..., bool] = lambda *values: True

    def fits(self, fields: tuple[str, ...], parameters: Mapping[str, float]) -> bool:
        """Whether this form gives what the parsed text would for a law of ``fields``
        (the fields a caller may supply) at ``parameters`` (name -> value)."""
        if set(fields) & set(parameters):
            return False                      # the parsed path names the clash
        if tuple(f for f in fields if f in self.fields) != self.fields:
            return False                      # a field the caller cannot supply
        if any(name not in parameters for name in self.parameters):
            return False                      # an unknown symbol
        try:
            values = [float(parameters[name]) for name in self.parameters]
        except (TypeError, ValueError):
            return False
        low, high = ORDINARY_RANGE
        if not all(v == 0 or (math.isfinite(v) and low <= abs(v) <= high) for v in values):
            return False
        return bool(self.keeps(*values))
