"""Laws as expressions (docs/model.md section 11): parsing without eval, symbolic
derivatives compiled to numpy, the built-in names as named expressions, errors."""

import re

import numpy as np
import pytest

import fipymodel as fm
from fipymodel.laws.expression import LawExpression, LawExpressionError
from fipymodel.laws.production import PRODUCTION_LAWS, LawError, production_law
from fipymodel.laws.viscosity import VISCOSITY_LAWS, viscosity_law
from fipymodel.scenes.parameters import PARAMETERS

J = np.linspace(1.0, 20.0, 77)
P = np.linspace(-0.5, 1.5, 77)
P[30] = 0.0                                  # the switch of Max(p, 0) itself
VALUES = dict(eta0=0.01, eta_star=0.1, lam=0.125)

#: each built-in law by the hand-coded formulas of the code before expressions:
#: eta(J) and d eta / dJ, typed here from the old laws/viscosity.py
HAND_CODED = {
    "exponential": (
        lambda J, eta0, eta_star, lam: eta0 + (eta_star - eta0) * np.exp(-lam * (J - 1.0)),
        lambda J, eta0, eta_star, lam: -lam * (eta_star - eta0) * np.exp(-lam * (J - 1.0))),
    "exponential-width": (
        lambda J, eta0, eta_star, lam: eta0 + (eta_star - eta0) * np.exp(-(J - 1.0) / lam),
        lambda J, eta0, eta_star, lam: -(eta_star - eta0) / lam * np.exp(-(J - 1.0) / lam)),
    "constant": (lambda J, eta0, eta_star, lam: np.full(J.shape, eta0),
                 lambda J, eta0, eta_star, lam: np.zeros(J.shape)),
    "constant-star": (lambda J, eta0, eta_star, lam: np.full(J.shape, eta_star),
                      lambda J, eta0, eta_star, lam: np.zeros(J.shape)),
}
#: each built-in text written differently, so that it is not recognised as the name
REWRITTEN = {
    "exponential": "(eta0) + (eta_star - eta0) * exp(-lam * (J - 1))",
    "exponential-width": "eta0 + exp((1 - J)/lam) * (eta_star - eta0)",
    "constant": "(eta0)",
    "constant-star": "(eta_star)",
    "compression-only": "-alpha * (J - 1) * Max(p, 0)",
    "literal": "-alpha * (J - 1) * p",
}


def relative(a, b):
    return np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300)


# -- the built-in laws as named expressions --------------------------------------

@pytest.mark.parametrize("name", list(VISCOSITY_LAWS))
@pytest.mark.parametrize("lam", [0.125, 0.5])
def test_builtin_viscosity_equals_the_hand_coded_law(name, lam):
    """eta and d eta / dJ of the name and of its rewritten text equal the old formulas
    to 1e-14 relative (measured: at most 2.2e-16, one rounding)."""
    values = dict(VALUES, lam=lam)
    eta, deta = (f(J, **values) for f in HAND_CODED[name])
    for law in (viscosity_law(name, **values), viscosity_law(REWRITTEN[name], **values)):
        assert relative(law(J), eta) <= 1e-14
        assert relative(law.derivative("J", J=J), deta) <= 1e-14
    assert viscosity_law(name, **values).formula.startswith(VISCOSITY_LAWS[name])


def test_degenerate_exponential_laws_are_constant():
    """lam = 0 or eta_star = eta0 remove J exactly (the old special cases)."""
    flat = viscosity_law("exponential", eta0=0.01, eta_star=0.1, lam=0.0)
    assert flat.constant and np.array_equal(flat(J), np.full(J.shape, 0.1))
    assert np.array_equal(flat.derivative("J", J), np.zeros(J.shape))
    assert viscosity_law("exponential", eta0=0.1, eta_star=0.1, lam=0.5).constant
    assert viscosity_law("exponential-width", eta0=0.1, eta_star=0.1, lam=0.5).constant
    assert not viscosity_law("exponential", **VALUES).constant
    assert flat.formula == "eta0 + (eta_star - eta0)*exp(-lam*(J - 1)) = 0.1"


def old_linearised(name, alpha, J, p):
    """(s, c, g) and d chi/dp of the old CompressionOnly and Literal classes."""
    pp, pm = np.maximum(p, 0.0), np.maximum(-p, 0.0)
    if name == "compression-only":
        return (alpha * pp, alpha * pp, np.zeros_like(J)), -alpha * (p > 0) * (J - 1.0)
    return (alpha * pp, alpha * pp + alpha * pm * (J - 1.0), alpha * pm), -alpha * (J - 1.0)


@pytest.mark.parametrize("name", list(PRODUCTION_LAWS))
def test_builtin_production_equals_the_hand_coded_law(name):
    """s and g exactly, c = chi + s J to 1e-14 relative, d chi/dp exactly (Heaviside
    taken 0 at p = 0: d Max(p, 0)/dp = (p > 0), as the old compression-only law)."""
    (s0, c0, g0), dp0 = old_linearised(name, 1.575, J, P)
    for law in (production_law(name, alpha=1.575), production_law(REWRITTEN[name], alpha=1.575)):
        s, c, g = law.linearised(J, P)
        assert np.array_equal(s, s0) and np.array_equal(g, g0)
        assert relative(c, c0) <= 1e-14
        assert np.array_equal(law.dchi_dp(J, P), dp0)


def test_only_a_builtin_name_keeps_the_J_bounds():
    """The projection onto [1, J0] is for the built-in compression-only law; a user
    expression (even the same formula) is 'user': nothing is known of its J range."""
    assert production_law("compression-only", alpha=1.0).keeps_J_below_inflow
    assert not production_law("compression-only", alpha=1.0).user
    assert not production_law("literal", alpha=1.0).keeps_J_below_inflow
    custom = production_law(REWRITTEN["compression-only"], alpha=1.0)
    assert custom.user and not custom.keeps_J_below_inflow
    assert fm.Model(fm.scene("paper", n=20, grinding=REWRITTEN["compression-only"])
                    ).balance("microinertia").bounds == (-np.inf, np.inf)


def test_a_builtin_name_takes_precedence_and_describe_prints_the_formula():
    assert viscosity_law("constant", eta0=0.5).formula == "eta0 = 0.5"
    described = fm.Model(fm.scene("paper", n=20)).describe()["equations"]
    assert any(VISCOSITY_LAWS["exponential"] in line for line in described["momentum (x, y)"])
    assert any(PRODUCTION_LAWS["compression-only"] in line for line in described["microinertia"])
    text = "eta0 + (eta_star - eta0)*exp(-lam*(J - 1)**2)"
    described = fm.Model(fm.scene("paper", n=20, viscosity=text)).describe()["equations"]
    assert any(text in line for line in described["momentum (x, y)"])


# -- the expression machinery ----------------------------------------------------

def test_declared_names_stay_symbols():
    """gamma, beta, S, N, E, I are sympy functions or constants; declared, they are symbols."""
    params = dict(VALUES, beta=2.0, gamma=3.0, S=5.0, N=7.0, E=11.0, I=13.0)
    law = viscosity_law("eta0*(1 + beta*0 + gamma*0)", parameters=params)
    assert law.constant and np.array_equal(law(J), np.full(J.shape, 0.01))
    law = viscosity_law("eta0 + beta*gamma*S*N*E*I*(J - 1)", parameters=params)
    assert relative(law(J), 0.01 + 30030.0 * (J - 1.0)) <= 1e-15
    assert np.all(law.derivative("J", J) == 30030.0)
    assert viscosity_law("eta0*pi", parameters=params)(J)[0] == pytest.approx(0.01 * np.pi,
                                                                              rel=1e-15)


def test_max_and_abs_derivatives_are_piecewise():
    """d Max(p, 0)/dp = (p > 0); d Abs(J - 1)/dJ = sign(J - 1); Min with three arguments."""
    law = LawExpression("Max(p, 0) + Abs(J - 5) + min(J, 3, p)", fields=("J", "p"),
                        parameters={})
    assert np.array_equal(law.derivative("p", J, P), 1.0 * (P > 0) + ((P < J) & (P < 3)))
    assert np.array_equal(law.derivative("J", J, P), np.sign(J - 5) + ((J < P) & (J < 3)))
    # (sympy orders the sum its own way: equal to a rounding)
    assert relative(law.value(J, P), np.maximum(P, 0) + np.abs(J - 5)
                    + np.minimum(np.minimum(J, 3), P)) <= 1e-15


def test_values_have_the_shape_of_the_fields():
    J2 = J.reshape(7, 11)
    assert viscosity_law("eta0", **VALUES)(J=J2).shape == (7, 11)
    assert viscosity_law("eta0 + 0*J + 1", **VALUES).derivative("J", J=J2).shape == (7, 11)
    assert production_law("-alpha*p", alpha=2.0).linearised(J2, J2)[0].shape == (7, 11)


def test_the_scene_accepts_an_expression_and_the_law_checks_it():
    """The Parameter accepts any non-empty string (kind stays the choice tuple); the
    law factory, called when the Model is built, parses it."""
    text = "eta0 + (eta_star - eta0)*exp(-lam*(J - 1))"
    assert fm.scene("paper", viscosity=text).viscosity == text
    assert PARAMETERS["grinding"].parse("-alpha*Max(p, 0)*(J - 1)") == "-alpha*Max(p, 0)*(J - 1)"
    assert PARAMETERS["viscosity"].kind == tuple(VISCOSITY_LAWS)
    with pytest.raises(fm.ParameterError, match="viscosity=' ' is not allowed.*or an expression"):
        fm.scene("paper", viscosity=" ")
    with pytest.raises(LawExpressionError, match="unknown symbol 'exponentail'.*built-in law: "
                                                 "exponential"):
        fm.Model(fm.scene("paper", n=20, viscosity="exponentail"))


# -- errors name the problem -----------------------------------------------------

@pytest.mark.parametrize("text, words", [
    ("eta0 * n_exp", [r"unknown symbol 'n_exp'", r"allowed symbols: fields J; parameters "
                      r"eta0, eta_star, lam", r"functions exp, log", r"column 8"]),
    ("eta0 + * J", [r"invalid syntax", r"column 8", r"\n    eta0 \+ \* J\n           \^"]),
    ("eta0 + (J", [r"'\(' was never closed", "column 8"]),
    ("J.__class__", [r"attribute access 'J.__class__' is not allowed", "column 2"]),
    ("__import__('os')", [r"unknown function '__import__'", "allowed functions: exp"]),
    ("exp(J).real", [r"attribute access"]),
    ("eta0 + p", [r"the field 'p' \(pressure\) is not available", r"available fields: J"]),
    ("eta0*T", [r"the field 'T' \(temperature", r"available fields: J"]),
    ("J[0]", [r"a subscript 'J\[0\]'"]),
    ("exp(x=J)", [r"keyword argument 'x' of exp"]),
    ("lambda: J", [r"a lambda"]),
    ("[J for J in (1, 2)]", [r"a comprehension"]),
    ("J ^ 2", [r"the operator \^ \(a power is \*\*\)"]),
    ("J < 2", [r"a comparison"]),
    ("exp(J, 2)", [r"exp takes exactly one argument, got 2"]),
    ("lam(J)", [r"'lam' is a symbol, not a function"]),
    ("eta0/(J - J)", [r"division by zero"]),
    ("eta0 + (eta_star - eta0)*exp(-(J - 1)/(lam - 0.125))", [r"undefined at the parameter "
                                                              r"values.*lam=0.125"]),
])
def test_a_bad_law_text_is_refused_naming_the_problem(text, words):
    with pytest.raises(LawExpressionError) as err:
        viscosity_law(text, **VALUES)
    for pattern in words:
        assert re.search(pattern, str(err.value)), (pattern, str(err.value))
    assert isinstance(err.value, fm.ParameterError)         # the CLI reports it as such


def test_a_non_finite_production_law_raises_law_error_naming_it():
    law = production_law("-alpha*p*(J - 1)/(J - 2)", alpha=1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        with pytest.raises(LawError, match=r"production law '-alpha\*p\*\(J - 1\)/\(J - 2\)' "
                                           r"returned -?inf at J=2, p=1"):
            law.linearised(np.array([3.0, 2.0]), np.array([1.0, 1.0]))


# -- solves (acceptance) ---------------------------------------------------------

FIELDS = ("vx", "vy", "p", "J")


@pytest.mark.parametrize("name", [
    "exponential", pytest.param("exponential-width", marks=pytest.mark.slow), "constant",
    "constant-star", "compression-only", "literal"])
def test_the_expression_of_each_builtin_law_gives_the_builtin_fields(name):
    """Paper n = 30 (paper-width for the width law: 20 s at the paper's eta0, eta_star),
    tolerance 1e-12: max |difference| / max |field| <= 1e-10 for vx, vy, p, J.  sympy
    brings a rewritten viscosity text to the built-in's expression (measured: 0); the
    rewritten production law is a user law (no projection of J onto [1, J0]), another
    Newton path to the same fields (measured: 1.1e-13 in vx)."""
    key = "viscosity" if name in VISCOSITY_LAWS else "grinding"
    base = "paper-width" if name == "exponential-width" else "paper"
    ref, mine = (fm.solve(fm.scene(base, n=30, tolerance=1e-12, **{key: law}))
                 for law in (name, REWRITTEN[name]))
    assert ref.attrs["converged"] == 1 and mine.attrs["converged"] == 1
    for field in FIELDS:
        a, b = ref[field].values, mine[field].values
        medium = np.isfinite(a)
        assert relative(b[medium], a[medium]) <= 1e-10, field


def hand_coded_exponential(J):
    """The paper's law at the paper's values, typed as numpy (a Python callable law)."""
    return 0.01 + (0.1 - 0.01) * np.exp(-0.125 * (np.asarray(J) - 1.0))


def test_the_expression_law_gives_the_fields_of_the_hand_coded_callable():
    """The built-in exponential law (symbolic derivative) against the same formula as a
    callable (central differences): paper n = 30, tolerance 1e-12, fields within 1e-10
    (measured: 1.8e-15 in vx)."""
    ref, mine = (fm.solve(fm.scene("paper", n=30, tolerance=1e-12, viscosity=law))
                 for law in (hand_coded_exponential, "exponential"))
    assert ref.attrs["converged"] == 1 and mine.attrs["converged"] == 1
    for field in FIELDS:
        a, b = ref[field].values, mine[field].values
        medium = np.isfinite(a)
        assert relative(b[medium], a[medium]) <= 1e-10, field


def test_a_law_with_max_and_abs_converges():
    """Not differentiable at J = 1 and p = 0: derivatives taken piecewise."""
    ds = fm.solve(fm.scene("paper", n=20,
                           viscosity="eta0 + (eta_star - eta0)*exp(-lam*Abs(J - 1))",
                           grinding="-alpha*Max(p, 0)*Max(J - 1, 0)"))
    assert ds.attrs["converged"] == 1
    assert np.nanmin(ds["J"].values) >= 1.0 - 1e-9


def test_a_non_positive_viscosity_law_stops_naming_cells_and_values():
    """eta0 - J < 0 at the inflow J0 = 20: a named stop (diverged-law), not a
    traceback, and not retried from a pseudo-transient start, which cannot mend a
    law (358 medium cells at n = 20)."""
    for continuation, reason in ((False, "diverged-law"), (True, "diverged-law")):
        with pytest.raises(fm.SolverDivergedError) as err:
            fm.solve(fm.scene("paper", n=20, viscosity="eta0 - J", continuation=continuation))
        text = str(err.value)
        assert err.value.reason == reason
        assert "viscosity law 'eta0 - J' gave non-positive or non-finite eta in 358 of 358 " \
               "cells (cell 0 at (x, y) = (-0.175, 0.025): eta = -19.99;" in text
        assert "at J in [20, 20]" in text
