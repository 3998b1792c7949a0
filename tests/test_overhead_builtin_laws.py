"""A built-in law's numpy form (laws/numpy_form.py) gives what its parsed text gives,
without sympy, and steps aside wherever the parsed text decides otherwise."""

import subprocess
import sys

import numpy as np
import pytest

from fipymodel.laws.expression import LawExpression, LawExpressionError
from fipymodel.laws.production import PRODUCTION_FORMS, PRODUCTION_LAWS
from fipymodel.laws.viscosity import VISCOSITY_FORMS, VISCOSITY_LAWS, thermal_text

FORMS = {**VISCOSITY_FORMS, **PRODUCTION_FORMS}
#: the fields a caller supplies to each text's law (a declared field "c" beside them)
CALLER_FIELDS = {text: (form.fields or ("J",)) + ("c",) for text, form in FORMS.items()}
#: round-off: the forms are written in the compiled texts' order of operations
RTOL = 1e-14


def _pair(text, parameters):
    """(the law bound with its numpy form, the same text parsed by sympy)."""
    fields = CALLER_FIELDS[text]
    return (LawExpression(text, fields=fields, parameters=parameters, form=FORMS[text]),
            LawExpression(text, fields=fields, parameters=parameters))


def _random_parameters(rng):
    """Parameter values of random sign and magnitude, 1e-3 ... 1e3, and an unused one."""
    names = ("alpha", "beta", "eta0", "eta_star", "lam")
    values = rng.choice([-1.0, 1.0], len(names)) * 10.0 ** rng.uniform(-3, 3, len(names))
    return {**dict(zip(names, values)), "unused": 7.0}


def test_every_builtin_text_has_a_numpy_form():
    texts = set(VISCOSITY_LAWS.values()) | set(PRODUCTION_LAWS.values())
    assert texts | {thermal_text(VISCOSITY_LAWS["exponential"])} == set(FORMS)


@pytest.mark.parametrize("text", sorted(FORMS))
def test_the_numpy_form_equals_the_parsed_law_on_random_inputs(text):
    rng = np.random.default_rng(sum(map(ord, text)))
    for _ in range(20):
        fast, parsed = _pair(text, _random_parameters(rng))
        assert fast.form is not None and parsed.form is None
        assert (fast.arguments, fast.constant, fast.constant_value) == (
            parsed.arguments, parsed.constant, parsed.constant_value)
        fields = {"J": rng.uniform(0.5, 25.0, 200), "p": rng.uniform(-2.0, 2.0, 200),
                  "T": rng.uniform(-1.0, 3.0, 200), "c": rng.uniform(0, 1, 200)}
        fields["p"][:5] = 0.0                    # the switch of Max(p, 0) itself
        given = {f: fields[f] for f in CALLER_FIELDS[text]}
        np.testing.assert_allclose(fast.value(**given), parsed.value(**given), rtol=RTOL,
                                   atol=0)
        for f in CALLER_FIELDS[text]:
            np.testing.assert_allclose(fast.derivative(f, **given),
                                       parsed.derivative(f, **given), rtol=RTOL, atol=0)


@pytest.mark.parametrize("text, values", [
    (VISCOSITY_LAWS["exponential"], dict(lam=0.0)),                  # J drops out
    (VISCOSITY_LAWS["exponential"], dict(eta_star=0.01)),            # = eta0: J drops out
    (VISCOSITY_LAWS["exponential"], dict(lam=1e-200)),               # beyond the range
    (VISCOSITY_LAWS["constant"], dict(eta0=1e150)),
    (thermal_text(VISCOSITY_LAWS["exponential"]), dict(beta=0.0)),   # T drops out
    (PRODUCTION_LAWS["compression-only"], dict(alpha=0.0)),          # a constant 0
    (PRODUCTION_LAWS["literal"], dict(alpha=0.0)),
])
def test_where_a_field_drops_out_or_a_value_is_extreme_the_text_is_parsed(text, values):
    parameters = {"alpha": 2.0, "beta": 0.5, "eta0": 0.01, "eta_star": 0.1, "lam": 0.125,
                  **values}
    fast, parsed = _pair(text, parameters)
    assert fast.form is None
    assert (fast.arguments, fast.constant, fast.constant_value) == (
        parsed.arguments, parsed.constant, parsed.constant_value)


@pytest.mark.parametrize("text, parameters, fields", [
    (VISCOSITY_LAWS["exponential-width"], dict(eta0=0.01, eta_star=0.1, lam=0.0), ("J",)),
    (VISCOSITY_LAWS["exponential"], dict(eta0=0.01, eta_star=0.1, lam=0.1, J=1.0), ("J",)),
    (VISCOSITY_LAWS["exponential"], dict(eta0=0.01, eta_star=0.1, lam=np.inf), ("J",)),
    (VISCOSITY_LAWS["exponential"], dict(eta0=0.01, lam=0.1), ("J",)),
    (VISCOSITY_LAWS["exponential"], dict(eta0=0.01, eta_star=0.1, lam=0.1), ("T",)),
])
def test_a_law_the_parsed_text_refuses_is_refused_with_its_message(text, parameters, fields):
    with pytest.raises(LawExpressionError) as parsed:
        LawExpression(text, fields=fields, parameters=parameters)
    with pytest.raises(LawExpressionError) as fast:
        LawExpression(text, fields=fields, parameters=parameters, form=FORMS[text])
    assert str(fast.value) == str(parsed.value)


def test_the_builtin_laws_bind_without_sympy_and_parse_when_asked():
    code = ("import sys\n"
            "from fipymodel.laws.viscosity import viscosity_law, with_temperature\n"
            "from fipymodel.laws.production import production_law\n"
            "values = dict(eta0=0.01, eta_star=0.1, lam=0.125, alpha=2.0)\n"
            "laws = [viscosity_law(n, parameters=values) for n in\n"
            "        ('exponential', 'exponential-width', 'constant', 'constant-star')]\n"
            "laws.append(with_temperature(laws[0], 0.5, values))\n"
            "laws += [production_law(n, alpha=2.0) for n in ('compression-only', 'literal')]\n"
            "assert 'sympy' not in sys.modules, 'sympy imported'\n"
            "print(laws[0].expression.expression)\n"
            "print('sympy' in sys.modules)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split("\n")[:2] == ["eta0 + (-eta0 + eta_star)*exp(-lam*(J - 1))", "True"]
