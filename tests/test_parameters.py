"""Parameters are declared once: the table gives the Scene, its docs, the CLI and every check."""

import ast
import re
import dataclasses
import pathlib

import pytest

import fipymodel as fm
from fipymodel.cli import main
from fipymodel.parameter import FLOATS, Parameter, ParameterError
from fipymodel.scenes.parameters import CALLABLE_OK, PARAMETERS, parse_value

PACKAGE = pathlib.Path(fm.__file__).parent
#: Scene fields that are not parameters
NOT_PARAMETERS = {"name", "description", "J_field", "mask"}
#: the defaults as they were written in the Scene dataclass before the table held them
#: (the paper's steady scene at n = 50)
PAPER_DEFAULTS = dict(
    g=0.907, alpha=1.575, J0=20.0, eta0=0.01, eta_star=0.1, lam=0.125, p0=0.0,
    H=1.0, L=0.5, L0=0.2, H1=0.7, n=50, allow_inexact_grid=False, domain="crusher",
    inertia=True, viscosity="exponential", grinding="compression-only", scheme="upwind",
    solver="coupled", linear_solver="auto", jacobian="auto", continuation=True,
    grid_sequencing=True, tolerance=1e-8, max_iterations=200, relax_velocity=0.9,
    relax_pressure=0.2, transient=False, dt=0.001, t_end=105.0, adaptive_dt=True, dt_max=10.0,
    initial="empty", snapshots=())


def test_every_scene_field_is_a_table_entry_with_the_table_default():
    fields = {f.name: f for f in dataclasses.fields(fm.Scene)}
    assert set(fields) - NOT_PARAMETERS == set(PARAMETERS)
    for name, p in PARAMETERS.items():
        assert fields[name].default == p.default, name
    assert {name: p.default for name, p in PARAMETERS.items()} == PAPER_DEFAULTS
    scene = fm.Scene()
    assert {name: getattr(scene, name) for name in PARAMETERS} == PAPER_DEFAULTS
    assert type(scene.J0) is float and type(scene.n) is int


def test_snapshots_is_a_table_entry():
    p = PARAMETERS["snapshots"]
    assert p.kind == FLOATS and p.default == () and p.unit == "1" and p.used_by == "transient"
    assert parse_value("snapshots", "0.5, 105,1") == (0.5, 105.0, 1.0)
    assert fm.scene("paper-startup", snapshots=[120, 1]).snapshots == (1.0, 120.0)   # sorted
    for bad, words in [((0.0,), "snapshots element 0.0 is out of range; allowed: (0.0, "),
                       ((2.0, -1.0), "snapshots element -1.0 is out of range"),
                       (("a",), "snapshots element 'a' must be a number"),
                       ("105", "snapshots='105' must be a list of numbers")]:
        with pytest.raises(ParameterError, match=re.escape("parameter " + words)):
            fm.scene("paper-startup", snapshots=bad)
    with pytest.raises(ParameterError,
                       match=re.escape("snapshots=(200.0,) must lie in (0, t_end=120.0]")):
        fm.scene("paper-startup", snapshots=(200,))
    with pytest.raises(ParameterError, match="parameter snapshots='1,x' must be comma-separated"):
        parse_value("snapshots", "1,x")


def _out_of_range(p: Parameter) -> list:
    """Values just outside ``p``'s range (its ends when the range is open there)."""
    bad = []
    if p.low is not None:
        bad.append(p.low if p.low_open else p.low - 1)
    if p.high is not None:
        bad.append(p.high * 10 if p.high > 0 else p.high + 1)
    return [(v,) if p.is_floats else v for v in bad]


NUMBERS = [p for p in PARAMETERS.values() if p.kind in (float, int) or p.is_floats]


@pytest.mark.parametrize("p", NUMBERS, ids=[p.name for p in NUMBERS])
def test_a_value_out_of_range_is_refused_the_same_way_everywhere(p):
    """Scene(...), ``--set`` and a scene file: one check, one message naming the parameter."""
    assert p.low is not None and p.high is not None, "every number of the table is bounded"
    for value in _out_of_range(p):
        messages = []
        text = ",".join(map(repr, value)) if p.is_floats else repr(value)
        toml = f"{p.name} = [{text}]" if p.is_floats else f"{p.name} = {text}"
        for make in (lambda: fm.Scene(**{p.name: value}),
                     lambda: parse_value(p.name, text),
                     lambda: fm.scene_from_toml(text=toml + "\n")):
            with pytest.raises(ParameterError, match=f"parameter {p.name}[= ]") as err:
                make()
            messages.append(str(err.value))
        assert "is out of range; allowed: " + p.describe_range().removeprefix("each in ") \
            in messages[0]
        assert len(set(messages)) == 1, messages


def test_a_choice_and_a_switch_are_refused_by_their_parse_method():
    with pytest.raises(ParameterError, match="parameter solver='magic' is not allowed"):
        parse_value("solver", "magic")
    with pytest.raises(ParameterError, match="parameter inertia='maybe' must be true or false"):
        parse_value("inertia", "maybe")
    assert parse_value("inertia", "off") is False and parse_value("n", "30") == 30
    assert CALLABLE_OK == {"viscosity", "grinding"}
    assert PARAMETERS["viscosity"].check(abs) is abs
    with pytest.raises(ParameterError, match="parameter scheme="):
        PARAMETERS["scheme"].check(abs)


def test_cli_parameters_prints_the_table(capsys):
    assert main(["parameters"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["name", "default", "allowed", "unit", "used", "by", "meaning"]
    rows = {line.split()[0]: line for line in lines[1:]}
    assert list(rows) == list(PARAMETERS)
    for name, p in PARAMETERS.items():
        words = rows[name].split()
        assert words[1] == str(p.default), name
        assert p.describe_range() in rows[name] and p.doc in rows[name]
        assert f" {p.unit or '-'} " in rows[name] and f" {p.used_by} " in rows[name], name
    assert "0.907" in rows["g"] and " 1 " in rows["g"] and "flow" in rows["g"]


def test_a_parameter_declared_outside_the_table_uses_the_same_code():
    """A user's balance declares its own parameter; the table's checks and parsing apply."""
    D = Parameter("D", float, default=0.1, low=0.0, low_open=True, unit="1",
                  doc="diffusivity", used_by="scalar")
    assert D.check(0.5) == 0.5 and D.check(2) == 2.0 and D.parse(" 0.25 ") == 0.25
    for bad in (0.0, -1, "x", float("nan"), True):
        with pytest.raises(ParameterError, match="parameter D="):
            D.check(bad)
    for text in ("0", "x", "inf"):
        with pytest.raises(ParameterError, match="parameter D="):
            D.parse(text)
    with pytest.raises(ParameterError) as mine:
        D.check(-1)
    with pytest.raises(ParameterError) as table:         # a table entry, the same class
        PARAMETERS["eta0"].check(-1)
    assert str(mine.value) == "parameter D=-1.0 is out of range; allowed: (0.0, inf]"
    assert str(table.value) == "parameter eta0=-1.0 is out of range; allowed: (0.0, 1000000.0]"
    assert all(type(p) is Parameter for p in PARAMETERS.values())
    assert "D : float, default 0.1" in D.doc_entry() and "used by scalar" in D.doc_entry()


@pytest.mark.parametrize("kwargs, words", [
    (dict(default=-1.0, low=0.0, unit="1"), "the default of D is not allowed"),
    (dict(default=0.1, low=0.0), "a number declares its unit"),
    (dict(default=0.1, low=1.0, high=0.0, unit="1"), "low=1.0 is above high=0.0"),
])
def test_a_bad_declaration_is_refused(kwargs, words):
    with pytest.raises(ParameterError, match=words):
        Parameter("D", float, **kwargs)


def test_the_scene_docstring_lists_every_parameter():
    """help(fm.Scene): name, type, default, range, unit, user and meaning of each."""
    doc = fm.Scene.__doc__
    for name, p in PARAMETERS.items():
        entry = f"    {name} : {p.type_name}, default {p.default!r}\n"
        assert entry in doc, name
        text = " ".join(re.split(r"\n    (?=\S)", doc.split(entry, 1)[1])[0].split())
        assert p.describe_range() in text and f"used by {p.used_by}" in text, name
        assert (f"unit {p.unit}" in text) == bool(p.unit) and p.doc[1:] in text, name
    for name in NOT_PARAMETERS:
        assert f"    {name} : " in doc


def _imports(path: pathlib.Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


def test_the_parameter_module_is_a_foundation_and_geometry_does_not_import_scenes():
    assert not any(n.startswith("fipymodel") for n in _imports(PACKAGE / "parameter.py"))
    for path in (PACKAGE / "geometry").glob("*.py"):
        assert not any(n.startswith("fipymodel.scenes") for n in _imports(path)), path.name
    assert fm.ParameterError is ParameterError


def test_the_table_offers_exactly_the_laws_that_exist():
    """The law names are listed twice (laws/ and the table): they must agree."""
    from fipymodel.laws.production import PRODUCTION_LAWS
    from fipymodel.laws.viscosity import VISCOSITY_LAWS
    assert PARAMETERS["viscosity"].kind == tuple(VISCOSITY_LAWS)
    assert PARAMETERS["grinding"].kind == tuple(PRODUCTION_LAWS) + ("none",)
