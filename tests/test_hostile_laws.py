"""Hostile law texts (the law-expression part of the hostile-input report): each case
id of the report is a test.  A hang becomes a refusal before sympy computes anything
large, a traceback becomes a LawExpressionError naming the law and the part to
change, a parameter named like a printed function works, and a law that is complex
or no viscosity is refused by name before any solve."""

import re
import warnings

import numpy as np
import pytest

import fipymodel as fm
from fipymodel.cli import main
from fipymodel.laws import expression
from fipymodel.laws.expression import LawExpression, LawExpressionError
from fipymodel.laws.production import production_law
from fipymodel.laws.viscosity import VISCOSITY_RANGE, viscosity_law

VALUES = dict(eta0=0.01, eta_star=0.1, lam=0.125)
J = np.linspace(1.0, 20.0, 39)


@pytest.fixture(autouse=True, scope="module")
def sympy_imported():
    """sympy is imported on the first law text (0.4 s): once, so a case takes its own time."""
    viscosity_law("eta0*exp(-lam*J)", **VALUES)


def refused(text, *patterns, **values):
    """The message of the LawExpressionError of viscosity law ``text``, checked for ``patterns``."""
    with pytest.raises(LawExpressionError) as err:
        viscosity_law(text, **(values or VALUES))
    message = str(err.value)
    for pattern in patterns:
        assert re.search(pattern, message), (pattern, message)
    assert isinstance(err.value, fm.ParameterError)      # the CLI's exit code 2
    return message


def cli(capsys, *argv):
    """(exit code, stderr) of the CLI; stderr never holds a traceback."""
    code = main(list(argv))
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    return code, err


# -- HANG: nothing sympy would compute without bound is built --------------------

def test_x63_a_tower_of_exp_is_refused_where_it_leaves_the_floats():
    """exp(exp(exp(exp(1)))) = exp(3.8e6) is beyond floats: refused before sympy
    evaluates the fifth exp (the report: never returned)."""
    with pytest.raises(LawExpressionError, match=r"viscosity law 'eta0\*exp\(exp\(exp\(exp\(exp"
                                                 r"\(1\)\)\)\)\)', column 10: 'exp\(exp\(exp\("
                                                 r"exp\(1\)\)\)\)' is beyond the float range"):
        fm.Model(fm.scene("paper", n=10, viscosity="eta0*exp(exp(exp(exp(exp(1)))))"))
    refused("eta0 + exp(10**300*log(2))*J", r"'exp\(10\*\*300\*log\(2\)\)' is beyond the float")
    refused("eta0 + J*exp(-10**300*log(2))", r"would be an exact number of about 3.01e\+299 "
                                             r"digits")
    refused("eta0 + ((2*J)**1000)**1000", r"'\(\(2\*J\)\*\*1000\)\*\*1000' is beyond the float")


def test_x64_an_exact_power_of_hundreds_of_millions_of_digits_is_refused():
    """10**-9**9 = 10**(-387420489): sympy would compute it exactly (215 MB at 20 s)."""
    message = refused("eta0 + J*10**-9**9", r"column 10: '10\*\*-9\*\*9' would be an exact "
                                            r"number of about 3.874e\+08 digits \(at most "
                                            f"{expression.MAX_POWER_DIGITS}")
    assert "10**(-3.874e+08)" in message
    # moderate exact powers stay exact
    law = viscosity_law("eta0 + 0.99**300*J", **VALUES)
    assert np.allclose(law(J), 0.01 + 0.99 ** 300 * J, rtol=1e-15)
    refused("eta0 + 0.99**3000*J", r"'0.99\*\*3000' would be an exact number of about 4.696e\+04")


# -- TRACEBACK: infinite, undefined, too long, too deep ---------------------------

def test_x23_log_of_zero_is_refused_by_the_cli_naming_the_law(capsys, tmp_path):
    out = tmp_path / "law.nc"
    code, err = cli(capsys, "run", "paper", "--n", "10", "--quiet", "--out", str(out),
                    "--set", "viscosity=log(0)")
    assert code == 2 and not out.exists()
    assert err.startswith("fipymodel: error: viscosity law 'log(0)', column 1: 'log(0)' is "
                          "infinite (sympy's complex infinity: a log of 0"), err


def test_x23b_a_production_law_with_log_of_zero_is_refused_naming_it():
    with pytest.raises(LawExpressionError, match=r"production law '-alpha\*p\*\(J-1\)\*log\(0\*J"
                                                 r"\)', column 16: 'log\(0\*J\)' is infinite"):
        fm.Model(fm.scene("paper", n=10, grinding="-alpha*p*(J-1)*log(0*J)"))


def test_x23c_zero_to_a_negative_power_is_refused(capsys):
    refused("0**(-1)", r"column 1: '0\*\*\(-1\)' is infinite")
    refused("eta0 + 1/(0*J)", r"division by zero")
    code, err = cli(capsys, "describe", "paper", "--n", "10", "--set", "viscosity=0**(-1)")
    assert code == 2 and "viscosity law '0**(-1)'" in err


def test_x60_a_run_of_two_thousand_signs_is_one_level():
    """2000 minus signs: built iteratively (the report: RecursionError); J*0 is 0."""
    text = "eta0 + " + "-" * 2000 + "J*0"
    law = fm.Model(fm.scene("paper", n=10, viscosity=text)).flow.viscosity
    assert law.constant and np.array_equal(law(J), np.full(J.shape, 0.01))
    assert viscosity_law("-" * 2001 + "J", **VALUES)(J=J).tolist() == (-J).tolist()


@pytest.mark.parametrize("terms", [501, 1000])
def test_x61_a_sum_of_a_thousand_terms_is_built_flat(terms):
    """One sympy Add (the report: RecursionError from 501 terms)."""
    law = viscosity_law("eta0" + " + 0*J" * terms, **VALUES)
    assert law.constant and law.expression.constant_value == 0.01
    law = viscosity_law("eta0" + " + 1e-3*J" * terms, **VALUES)
    assert np.allclose(law(J), 0.01 + terms * 1e-3 * J, rtol=1e-13)
    assert np.allclose(law.derivative("J", J), terms * 1e-3, rtol=1e-13)


def test_x62_the_budget_of_a_law_text_is_named():
    """30000 terms (the report: RecursionError in ast construction): too long; the
    other limits, parts and nesting, and Python's parser's own, are named too."""
    long = "eta0" + " + 0*J" * 30000
    refused(long, r"is too long \(180004 characters\); a law may have at most 10000 "
                  r"characters, 5000 parts .* and 40 levels of nesting")
    refused("+".join(["-" * 40 + "J"] * 120), r"has more than 5000 parts")
    # 40 levels: 39 calls and J; J in 40 calls is the 41st level
    assert viscosity_law("sin(" * 39 + "J" + ")" * 39, **VALUES)(J=J).shape == J.shape
    refused("sin(" * 40 + "J" + ")" * 40, r"column 161: nested more than 40 levels deep")
    refused("-" * 9000 + "J", r"nested too deeply for Python's parser")
    refused("(" * 300 + "J" + ")" * 300, r"too many nested parentheses")
    refused("eta0 + " + "9" * 400 + "*J", r"the number '9999.* is beyond the float range")


# -- names that clash with printed functions and helpers --------------------------

SIGN_SCENE = """base = "paper"
n = 10
viscosity = "eta0*(1 + {name}*Abs(J - 5))"
[parameters]
{name} = 0.1
"""
LAW_MAX_SCENE = """base = "paper"
n = 10
viscosity = "eta0 + {name}*Max(J-5, 0)*eta0"
[parameters]
{name} = 0.1
"""


def laws_of(template, *names):
    return [fm.Model(fm.scene_from_toml(text=template.format(name=name))).flow.viscosity
            for name in names]


def test_s46_a_parameter_called_sign_gives_the_law_of_any_other_name():
    """Abs gives sign in the derivative; a parameter called sign shadowed numpy's sign
    in the compiled code (the report: 'float' object is not callable).  The same
    fields as with the parameter renamed, to the bit."""
    mine, renamed = laws_of(SIGN_SCENE, "sign", "sgn")
    assert np.array_equal(mine(J=J), renamed(J=J))
    assert np.array_equal(mine.derivative("J", J=J), renamed.derivative("J", J=J))
    assert np.allclose(mine.derivative("J", J=J), 0.01 * 0.1 * np.sign(J - 5), rtol=1e-15)
    ours, theirs = (fm.solve(fm.scene_from_toml(text=SIGN_SCENE.format(name=name)))
                    for name in ("sign", "sgn"))
    assert ours.attrs["converged"] == 1
    for field in ("vx", "vy", "p", "J"):
        np.testing.assert_array_equal(ours[field].values, theirs[field].values)


def test_s47_a_parameter_called_law_max_does_not_shadow_the_helper():
    mine, renamed = laws_of(LAW_MAX_SCENE, "law_max", "c")
    assert np.array_equal(mine(J=J), renamed(J=J))
    assert np.array_equal(mine.derivative("J", J=J), renamed.derivative("J", J=J))
    assert np.allclose(mine(J=J), 0.01 + 0.1 * np.maximum(J - 5, 0) * 0.01, rtol=1e-15)


@pytest.mark.parametrize("name", ["exp", "log", "numpy", "law_min", "law_step", "builtins",
                                  "range", "Abs", "Heaviside", "_law_argument_0"])
def test_any_parameter_name_is_only_a_symbol(name):
    """A call is the function, a name the parameter: exp*exp(J) with exp = 0.5."""
    law = viscosity_law(f"eta0 + {name}*exp(-J)*Heaviside(J - 2) + Max(J, 3)*0.001",
                        parameters={**VALUES, name: 0.5})
    expected = 0.01 + 0.5 * np.exp(-J) * (J > 2) + np.maximum(J, 3) * 0.001
    assert np.allclose(law(J), expected, rtol=1e-14)
    assert np.allclose(law.derivative("J", J), -0.5 * np.exp(-J) * (J > 2) + 0.001 * (J > 3),
                       rtol=1e-14)


def test_the_other_user_parameter_fixtures_end_well():
    """up_exp, up_pi, up_keyword of the report: a parameter exp, pi (it is the parameter,
    not the constant) and a keyword's name beside the law's lambda_."""
    scenes = {'viscosity = "eta0*(1+exp)"\n[parameters]\nexp = 0.1': 0.011,
              'viscosity = "eta0*(1+pi)"\n[parameters]\npi = 3.0': 0.04,
              'viscosity = "eta0 + (eta_star - eta0) * J**(-lambda_)"\n[parameters]\n'
              'lambda = 0.1\nlambda_ = 0.5': 0.01 + 0.09 / 2}
    for body, eta in scenes.items():
        law = fm.Model(fm.scene_from_toml(text=f'base = "paper"\nn = 10\n{body}\n')).flow.viscosity
        assert law(J=np.array([4.0]))[0] == pytest.approx(eta, rel=1e-15)


# -- POOR messages: complex values, no viscosity ----------------------------------

def test_z02_a_complex_law_is_refused_naming_the_part(capsys, tmp_path):
    """(-1)**J is complex for J not an integer (the report: ComplexWarning, then a
    no-steady-state hint)."""
    out = tmp_path / "law.nc"
    code, err = cli(capsys, "run", "paper", "--n", "10", "--quiet", "--out", str(out),
                    "--set", "viscosity=eta0*(1 + (-1)**J)")
    assert code == 2 and not out.exists()
    assert err.startswith("fipymodel: error: viscosity law 'eta0*(1 + (-1)**J)', column 11: "
                          "'(-1)**J' is a negative number to a power that is not an integer: "
                          "its values are complex, not real"), err
    refused("eta0 + sqrt(-1)*J", r"'sqrt\(-1\)' is the square root of a negative number")
    refused("eta0 + log(-2)*J", r"'log\(-2\)' is complex, not real")
    refused("eta0 + (eta0 - 1)**J", r"at the parameter values eta0=0.01.*is a negative number "
                                    r"to a power that is not an integer")
    refused("eta0 + sqrt(eta0 - 1)*J", r"at the parameter values eta0=0.01: sqrt\(eta0 - 1\) "
                                       r"is the square root of a negative number")
    refused("eta0 + log(eta0 - 1)*J", r"the law is complex, not real, at the parameter values "
                                      r"eta0=0.01 \(it becomes")


@pytest.mark.parametrize("text, value", [("0*J + 1e-300", "1e-300"), ("-eta0", "-0.01"),
                                         ("eta0 - 0.01", "0"), ("1e200*1e200", "1e\\+400")])
def test_x57_a_constant_that_is_no_viscosity_is_refused_before_the_solve(text, value):
    """A constant law must lie in VISCOSITY_RANGE (the report: 1e-300 diverged with a
    misleading hint)."""
    with pytest.raises(LawExpressionError) as err:
        fm.Model(fm.scene("paper", n=10, viscosity=text))
    message = str(err.value)
    if value == "1e\\+400":
        assert "'1e200*1e200' is beyond the float range" in message
        return
    assert re.search(rf"viscosity law '{re.escape(text)}' is the constant eta = {value}: a "
                     r"viscosity must (be positive|lie in \[1e-100, 1e\+100\])", message), message
    assert VISCOSITY_RANGE == (1e-100, 1e100)


def test_x57_through_the_cli(capsys, tmp_path):
    code, err = cli(capsys, "run", "paper", "--n", "10", "--quiet", "--out",
                    str(tmp_path / "law.nc"), "--set", "viscosity=0*J + 1e-300")
    assert code == 2 and "viscosity law '0*J + 1e-300' is the constant eta = 1e-300" in err
    code, err = cli(capsys, "describe", "paper", "--n", "10", "--set", "viscosity=constant",
                    "--set", "eta0=1e-300")
    assert code == 2 and "viscosity law 'constant' (eta0) is the constant eta = 1e-300" in err


def test_law_evaluation_keeps_numpy_warnings_to_itself():
    """Overflow in exp gives inf (the flow names the law: ViscosityError), no RuntimeWarning."""
    law = viscosity_law("eta0*exp(1000*J)", **VALUES)
    chi = production_law("-alpha*p*(J - 1)*exp(1000*J)", alpha=1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert np.all(np.isinf(law(J))) and np.all(np.isinf(law.derivative("J", J)))
        assert np.isinf(chi.expression.value(np.array([20.0]), np.array([1.0]))).all()
