"""The floors of the package: which layer may import which, and no private access across modules."""

import ast
import importlib
import pathlib
import pkgutil
import re

import pytest

import fipymodel as fm

ROOT = pathlib.Path(fm.__file__).parent

#: the layer of ``import fipymodel`` and of ``from fipymodel import X`` for an X
#: that is no module of its own (a name the package root re-exports)
PACKAGE_ROOT = "root"

#: layer -> the fipymodel layers it must not import
FORBIDDEN = {
    "version": {"parameter", "exact_profiles", "geometry", "fv", "laws", "parameter_tables",
                "balances", "solvers", "scenes", "output", "model", "runner", "sweeps", "cli",
                "cli_arguments", "cli_settings", "verification"},
    "exact_profiles": {"parameter", "geometry", "fv", "laws", "parameter_tables", "balances",
                       "solvers", "scenes", "output", "model", "runner", "sweeps", "cli",
                       "cli_arguments", "cli_settings", "verification"},
    "parameter": {"geometry", "fv", "laws", "balances", "solvers", "scenes", "output", "model",
                  "runner", "sweeps", "cli", "cli_arguments", "cli_settings", "verification"},
    "geometry": {"fv", "laws", "balances", "solvers", "scenes", "output", "model", "runner", "sweeps", "cli", "cli_arguments", "cli_settings"},
    "fv": {"laws", "balances", "solvers", "scenes", "output", "model", "runner", "sweeps", "cli", "cli_arguments", "cli_settings"},
    "laws": {"balances", "solvers", "scenes", "output", "model", "runner", "sweeps", "cli", "cli_arguments", "cli_settings"},
    "parameter_tables": {"balances", "solvers", "scenes", "output", "model", "runner", "sweeps",
                         "cli", "cli_arguments", "cli_settings", "verification"},
    "balances": {"solvers", "scenes", "output", "model", "runner", "sweeps", "cli", "cli_arguments", "cli_settings"},
    "solvers": {"scenes", "output", "model", "runner", "sweeps", "cli", "cli_arguments", "cli_settings"},
    "scenes": {"balances", "solvers", "output", "model", "runner", "sweeps", "cli",
               "cli_arguments", "cli_settings"},
    "model": {"solvers", "output", "runner", "sweeps", "cli", "cli_arguments", "cli_settings"},
    "output": {"verification", "runner", "sweeps", "cli", "cli_arguments", "cli_settings"},
    "verification": {"output", "sweeps", "cli", "cli_arguments", "cli_settings"},
    "sweeps": {"cli", "cli_arguments", "cli_settings"},
}


def modules():
    return sorted(p for p in ROOT.rglob("*.py"))


def layer(path: pathlib.Path) -> str:
    parts = path.relative_to(ROOT).parts
    return parts[0] if len(parts) > 1 else path.stem


def imported_names(tree: ast.AST) -> set[str]:
    """Every dotted name of fipymodel a module imports (``from a.b import c``: ``a.b.c``)."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.update(f"{node.module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return {name for name in out if name.split(".")[0] == "fipymodel"}


def is_submodule(name: str) -> bool:
    """Whether ``fipymodel.<name>`` is a module or package of its own."""
    return (ROOT / name).is_dir() or (ROOT / f"{name}.py").is_file()


def imported_layers(tree: ast.AST) -> set[str]:
    """The layers a module imports; the package root is the layer :data:`PACKAGE_ROOT`."""
    out = set()
    for name in imported_names(tree):
        parts = name.split(".")
        out.add(parts[1] if len(parts) > 1 and is_submodule(parts[1]) else PACKAGE_ROOT)
    return out


@pytest.mark.parametrize("path", modules(), ids=lambda p: str(p.relative_to(ROOT)))
def test_a_layer_imports_only_the_floors_below_it(path):
    tree = ast.parse(path.read_text())
    bad = imported_layers(tree) & FORBIDDEN.get(layer(path), set())
    assert not bad, f"{path.relative_to(ROOT)} ({layer(path)}) imports {sorted(bad)}"


def test_the_layers_see_the_package_root():
    """``import fipymodel`` and ``from fipymodel import X`` are imports of the root layer,
    ``from fipymodel import parameter`` of the module's own."""
    assert imported_layers(ast.parse("import fipymodel as fm")) == {PACKAGE_ROOT}
    assert imported_layers(ast.parse("from fipymodel import solve")) == {PACKAGE_ROOT}
    assert imported_layers(ast.parse("from fipymodel import parameter")) == {"parameter"}
    assert imported_layers(ast.parse("import fipymodel.output.dataset")) == {"output"}


@pytest.mark.parametrize("path", [p for p in modules() if p != ROOT / "__init__.py"],
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_no_module_imports_the_package_root(path):
    """The root imports every floor; a module that imports it depends on all of them
    (``__version__`` is read from ``fipymodel.version``)."""
    assert PACKAGE_ROOT not in imported_layers(ast.parse(path.read_text())), \
        f"{path.relative_to(ROOT)} imports the package root"


def balance_modules_imported(path: pathlib.Path) -> set[str]:
    """The modules of ``fipymodel.balances`` that the module at ``path`` imports
    (``__init__`` for the package itself)."""
    return {(name.split(".") + ["__init__"])[2]
            for name in imported_names(ast.parse(path.read_text()))
            if name.split(".")[1:2] == ["balances"]}


@pytest.mark.parametrize("path", sorted((ROOT / "solvers").glob("*.py")),
                         ids=lambda p: p.name)
def test_the_generic_solvers_take_only_the_balance_interface(path):
    """A solver knows a balance by ``balances.base`` (State, StepContext, FLUX,
    Unknown); the errors it catches come from the laws, below the balances."""
    assert balance_modules_imported(path) <= {"base"}


def string_constants(path: pathlib.Path) -> set[str]:
    return {node.value for node in ast.walk(ast.parse(path.read_text()))
            if isinstance(node, ast.Constant) and isinstance(node.value, str)}


@pytest.mark.parametrize("name", ["newton.py", "newton_system.py"])
def test_the_newton_solver_names_no_unknown_of_the_flow(name):
    """The flow's unknowns come from the flow balance (``model.flow.unknowns``)."""
    named = string_constants(ROOT / "solvers" / name) & {"vx", "vy", "p"}
    assert not named, f"solvers/{name} names {sorted(named)}"


def test_the_result_builder_special_cases_no_balance():
    """``output/dataset.py`` takes what a result reports of a balance from the balance
    (its unknowns, its ``diagnostics``): no balance module, no balance asked for by name."""
    path = ROOT / "output" / "dataset.py"
    assert balance_modules_imported(path) <= {"base"}
    by_name = [node.lineno for node in ast.walk(ast.parse(path.read_text()))
               if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
               and node.func.attr == "balance"]
    assert not by_name, f"model.balance(...) on lines {by_name}"


#: private names of other libraries read on purpose, with the reason
FOREIGN_PRIVATE = {
    "_exit": "os._exit: the documented way to end a worker process at once",
    "_call_pardiso": "pypardiso: the factor-reusing solve (phase 33) without its matrix check",
    "_faceAreas": "FiPy mesh geometry (fv/operators.py only)",
    "_cellDistances": "FiPy mesh geometry (fv/operators.py only)",
    "_prepareLinearSystem": "FiPy's assembled matrix of a term (fv/operators.py only)",
}


def private_home(reason: str) -> str | None:
    """The one module a foreign private name is allowed in ("(... only)"), or None."""
    found = re.search(r"\(([\w/.]+) only\)", reason)
    return found.group(1) if found else None


def own_private_names(tree: ast.AST) -> set[str]:
    """Private names a module defines itself (attributes it assigns, its functions)."""
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
            names.add(node.attr)
        elif isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            names.add(node.name)
    return {n for n in names if n.startswith("_")}


@pytest.mark.parametrize("path", modules(), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_private_attribute_of_another_module(path):
    """``x._name`` only for names the module itself defines; FiPy's private mesh
    API only in the one module each name is allowed in."""
    tree = ast.parse(path.read_text())
    own = own_private_names(tree)
    here = path.relative_to(ROOT).as_posix()
    hits = []
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and node.attr.startswith("_")
                and not node.attr.startswith("__") and node.attr not in own):
            reason = FOREIGN_PRIVATE.get(node.attr, "")
            if not reason or private_home(reason) not in (None, here):
                hits.append(f"line {node.lineno}: .{node.attr}")
    assert not hits, hits


def test_no_module_is_shadowed_by_a_function_of_the_same_name():
    for info in pkgutil.walk_packages(fm.__path__, "fipymodel."):
        parent, _, name = info.name.rpartition(".")
        module = importlib.import_module(info.name)
        owner = importlib.import_module(parent)
        assert getattr(owner, name, module) is module, f"{info.name} is shadowed"
