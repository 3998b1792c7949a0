"""Parameters are declared once: the table gives the Scene, its docs, the CLI and every check."""

import ast
import importlib
import pkgutil
import re
import dataclasses
import pathlib

import pytest

import fipymodel as fm
from fipymodel.cli import main
from fipymodel.balances.flow import FlowBalance
from fipymodel.balances.microinertia import MicroinertiaBalance
from fipymodel.balances.energy import EnergyBalance
from fipymodel.balances.spin import SpinBalance
from fipymodel.laws.production import production_law
from fipymodel.parameter import FLOATS, Parameter, ParameterError, choice, number, switch, used_by
from fipymodel.scenes.parameters import CALLABLE_OK, PARAMETERS, parse_value
from fipymodel.solvers.linear import DirectSolver, available_backends
from fipymodel.solvers.simple import solve_simple
from fipymodel.solvers.steady import SteadyStrategy

PACKAGE = pathlib.Path(fm.__file__).parent
#: Scene fields that are not parameters
NOT_PARAMETERS = {"name", "description", "user_parameters", "dimensional", "J_field", "mask",
                  "fields"}
#: the defaults as they were written in the Scene dataclass before the table held them
#: (the paper's steady scene at n = 50)
PAPER_DEFAULTS = dict(
    g=0.907, alpha=1.575, J0=20.0, eta0=0.01, eta_star=0.1, lam=0.125, p0=0.0,
    inlet_velocity=None, outlet_velocity=None, feed_rate=None, feed_profile="uniform",
    compressible=False, density="exp(p/K)*(1+delta*(J0-J)/(J0-1))", K=10.0, delta=0.1,
    zeta=0.0, face_density="central", geometry="plane", H=1.0, L=0.5, L0=0.2, H1=0.7, wall_angle=None, shape=None, n=50, allow_inexact_grid=False, domain="crusher",
    inertia=True, viscosity="exponential", grinding="compression-only", scheme="upwind",
    kappa=0.0, gamma=0.0, s=0.0, spin_walls="zero", spin_inlet="zero",
    energy=False, Pe=100.0, Ec=1.0, beta=0.0, thermal_inlet="fixed", thermal_walls="isothermal",
    thermal_scheme="upwind",
    solver="coupled", linear_solver="auto", jacobian="auto", continuation=True,
    grid_sequencing=True, thermal_branch="check", tolerance=1e-8, max_iterations=200, relax_velocity=0.9,
    relax_pressure=0.2, transient=False, dt=0.001, t_end=105.0, adaptive_dt=True, dt_max=10.0,
    initial="empty", snapshots=(), max_steps=100_000, time_tolerance=None)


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
    out = capsys.readouterr().out
    table, dimensional = out.split("\n\n", 1)          # the table, then the [dimensional] keys
    lines = table.splitlines()
    assert lines[0].split() == ["name", "default", "allowed", "unit", "used", "by", "meaning"]
    rows = {line.split()[0]: line for line in lines[1:]}
    assert dimensional.startswith("[dimensional]") and "alpha0   Pa-1 s-1" in dimensional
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


def test_the_short_forms_make_the_same_parameters():
    assert number("D", float, 0.1, 0.0, 1.0, "diffusivity", low_open=True) == Parameter(
        "D", float, 0.1, low=0.0, high=1.0, low_open=True, unit="1", doc="diffusivity")
    assert number("T", float, 1.0, 0.0, 9.0, "time", unit="s").unit == "s"
    assert switch("on", True, "a switch") == Parameter("on", bool, True, doc="a switch")
    assert choice("law", ["a", "b"], "a", "a law", callable_ok=True) == Parameter(
        "law", ("a", "b"), "a", doc="a law", callable_ok=True)
    group = used_by("scalar", switch("on", True, "a switch"), number("D", int, 1, 0, 9, "d"))
    assert type(group) is tuple and [p.used_by for p in group] == ["scalar", "scalar"]
    assert used_by("scalar", group[0])[0] is group[0]       # already its user: the same object


@pytest.mark.parametrize("balance", [FlowBalance, MicroinertiaBalance, SpinBalance, EnergyBalance],
                         ids=lambda b: b.name)
def test_a_balance_declares_its_parameters_and_the_table_holds_them(balance):
    """The table's entry is the balance's own Parameter object, used by the balance."""
    assert balance.parameters
    for p in balance.parameters:
        assert PARAMETERS[p.name] is p and p.used_by == balance.name, p.name
    expected = {"flow": ["g", "p0", "inertia", "domain", "viscosity", "eta0", "eta_star", "lam",
                         "inlet_velocity", "outlet_velocity", "feed_rate", "feed_profile"],
                "microinertia": ["grinding", "alpha", "J0", "scheme"],
                "spin": ["kappa", "gamma", "s", "spin_walls", "spin_inlet"],
                "energy": ["energy", "Pe", "Ec", "beta", "thermal_inlet", "thermal_walls",
                           "thermal_scheme"]}
    assert [p.name for p in balance.parameters] == expected[balance.name]


def _declarations() -> dict[int, tuple[str, Parameter]]:
    """Every Parameter a module of the package declares (a module-level tuple of
    Parameters, or a balance class's ``parameters``), by id, with its declarer:
    ``fipymodel.parameter_tables`` before the balances and solvers that hold the
    same objects; the scenes package only collects, so it is left out."""
    found = {}
    infos = sorted(pkgutil.walk_packages(fm.__path__, "fipymodel."),
                   key=lambda info: not info.name.startswith("fipymodel.parameter_tables"))
    for info in infos:
        if info.name.startswith("fipymodel.scenes"):
            continue
        module = importlib.import_module(info.name)
        for name, value in vars(module).items():
            if (isinstance(value, type) and issubclass(value, fm.Balance)
                    and value.__module__ == module.__name__):
                name, value = f"{value.__name__}.parameters", value.parameters
            if (isinstance(value, tuple) and value
                    and all(isinstance(p, Parameter) for p in value)):
                for p in value:
                    found.setdefault(id(p), (f"{info.name}.{name}", p))
    return found


def test_the_table_is_exactly_the_union_of_the_declarations():
    """No table entry that no module declares, no declaration missing from the table."""
    declared = _declarations()
    assert set(declared) == {id(p) for p in PARAMETERS.values()}
    by_name = {p.name: where for where, p in declared.values()}
    assert set(by_name) == set(PARAMETERS)
    assert by_name["relax_velocity"] == "fipymodel.parameter_tables.solvers.SIMPLE_PARAMETERS"
    assert by_name["linear_solver"].startswith("fipymodel.parameter_tables.solvers.")
    assert by_name["n"] == "fipymodel.geometry.gridcheck.GRID_PARAMETERS"
    assert by_name["H"] == "fipymodel.geometry.shapes.GEOMETRY_PARAMETERS"
    assert by_name["lam"] == "fipymodel.parameter_tables.balances.FLOW_PARAMETERS"
    assert {p.used_by for p in PARAMETERS.values()} == {
        "flow", "microinertia", "spin", "compressible", "energy", "geometry", "grid", "solver",
        "newton", "simple", "transient"}


def test_the_solvers_and_balances_check_with_the_table_entries_themselves():
    from fipymodel.balances import microinertia
    from fipymodel.solvers import linear, simple, steady
    assert PARAMETERS["scheme"] is microinertia.SCHEME
    assert PARAMETERS["relax_velocity"] is simple.RELAX_VELOCITY
    assert PARAMETERS["relax_pressure"] is simple.RELAX_PRESSURE
    assert PARAMETERS["linear_solver"] is linear.LINEAR_SOLVER
    assert PARAMETERS["solver"] is steady.SOLVER
    assert simple.VARIANT.kind == simple.VARIANTS == PARAMETERS["solver"].kind[1:]


def _message(parameter: str, value) -> str:
    with pytest.raises(ParameterError) as err:
        PARAMETERS[parameter].check(value)
    return str(err.value)


@pytest.mark.parametrize("name, value", [("relax_velocity", 0.9995), ("relax_velocity", 0.0),
                                         ("relax_pressure", 1.5), ("relax_pressure", True)])
def test_solve_simple_checks_the_relaxation_with_the_table_entry(name, value):
    """solve_simple used its own check, (0, 1) for relax_velocity, which let
    0.9995 through that a Scene refuses; now one Parameter decides, one message."""
    model = fm.Model(fm.scene("channel", n=10))
    with pytest.raises(ParameterError) as err:
        solve_simple(model, tolerances=fm.Tolerances(max_iterations=1), **{name: value})
    assert str(err.value) == _message(name, value)
    assert f"parameter {name}={value!r}" in str(err.value)
    assert PARAMETERS[name].describe_range() in str(err.value)


def test_the_solvers_check_their_choices_with_the_declared_parameters():
    model = fm.Model(fm.scene("channel", n=10))
    with pytest.raises(ParameterError, match=re.escape(
            "parameter variant='coupled' is not allowed; allowed: one of simplec, simple")):
        solve_simple(model, variant="coupled")
    assert set(PARAMETERS["solver"].kind) == {"coupled", "simplec", "simple"}
    with pytest.raises(ParameterError) as err:
        SteadyStrategy(solver="magic")
    assert str(err.value) == _message("solver", "magic")
    with pytest.raises(ParameterError) as err:
        DirectSolver(backend="magic")
    assert str(err.value) == _message("linear_solver", "magic")
    assert "allowed: one of auto, superlu, pardiso" in str(err.value)
    if "pardiso" not in available_backends():
        with pytest.raises(ValueError, match="linear backend 'pardiso' needs pypardiso"):
            DirectSolver(backend="pardiso")
    with pytest.raises(ParameterError) as err:
        MicroinertiaBalance(model.disc, J0=20.0, law=production_law("literal", alpha=1.0),
                            scheme="central")
    assert str(err.value) == _message("scheme", "central")
