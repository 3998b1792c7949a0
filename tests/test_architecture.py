"""The floors of the package: which layer may import which, and no private access across modules."""

import ast
import importlib
import pathlib
import pkgutil

import pytest

import fipymodel as fm

ROOT = pathlib.Path(fm.__file__).parent

#: layer -> the fipymodel layers it must not import
FORBIDDEN = {
    "parameter": {"geometry", "fv", "laws", "balances", "solvers", "scenes", "output", "model",
                  "runner", "sweeps", "cli", "cli_arguments", "cli_settings", "verification"},
    "geometry": {"fv", "laws", "balances", "solvers", "scenes", "output", "model", "runner", "sweeps", "cli", "cli_arguments", "cli_settings"},
    "fv": {"laws", "balances", "solvers", "scenes", "output", "model", "runner", "sweeps", "cli", "cli_arguments", "cli_settings"},
    "laws": {"balances", "solvers", "scenes", "output", "model", "runner", "sweeps", "cli", "cli_arguments", "cli_settings"},
    "balances": {"solvers", "scenes", "output", "model", "runner", "sweeps", "cli", "cli_arguments", "cli_settings"},
    "solvers": {"scenes", "output", "model", "runner", "sweeps", "cli", "cli_arguments", "cli_settings"},
    "scenes": {"output", "model", "runner", "sweeps", "cli", "cli_arguments", "cli_settings"},
    "model": {"solvers", "output", "runner", "sweeps", "cli", "cli_arguments", "cli_settings"},
    "output": {"runner", "sweeps", "cli", "cli_arguments", "cli_settings"},
    "sweeps": {"cli", "cli_arguments", "cli_settings"},
}


def modules():
    return sorted(p for p in ROOT.rglob("*.py"))


def layer(path: pathlib.Path) -> str:
    parts = path.relative_to(ROOT).parts
    return parts[0] if len(parts) > 1 else path.stem


def imported_layers(tree: ast.AST) -> set[str]:
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("fipymodel."):
            out.add(node.module.split(".")[1])
        elif isinstance(node, ast.Import):
            out.update(a.name.split(".")[1] for a in node.names if a.name.startswith("fipymodel."))
    return out


@pytest.mark.parametrize("path", modules(), ids=lambda p: str(p.relative_to(ROOT)))
def test_a_layer_imports_only_the_floors_below_it(path):
    tree = ast.parse(path.read_text())
    bad = imported_layers(tree) & FORBIDDEN.get(layer(path), set())
    assert not bad, f"{path.relative_to(ROOT)} ({layer(path)}) imports {sorted(bad)}"


#: private names of other libraries read on purpose, with the reason
FOREIGN_PRIVATE = {
    "_exit": "os._exit: the documented way to end a worker process at once",
    "_call_pardiso": "pypardiso: the factor-reusing solve (phase 33) without its matrix check",
    "_faceAreas": "FiPy mesh geometry (fv/operators.py only)",
    "_cellDistances": "FiPy mesh geometry (fv/operators.py only)",
    "_prepareLinearSystem": "FiPy's assembled matrix of a term (fv/operators.py only)",
}
FIPY_PRIVATE_HOME = "fv/operators.py"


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
    API only in fv/operators.py."""
    tree = ast.parse(path.read_text())
    own = own_private_names(tree)
    here = path.relative_to(ROOT).as_posix()
    hits = []
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and node.attr.startswith("_")
                and not node.attr.startswith("__") and node.attr not in own):
            reason = FOREIGN_PRIVATE.get(node.attr, "")
            if not reason or ("fv/operators.py only" in reason and here != FIPY_PRIVATE_HOME):
                hits.append(f"line {node.lineno}: .{node.attr}")
    assert not hits, hits


def test_no_module_is_shadowed_by_a_function_of_the_same_name():
    for info in pkgutil.walk_packages(fm.__path__, "fipymodel."):
        parent, _, name = info.name.rpartition(".")
        module = importlib.import_module(info.name)
        owner = importlib.import_module(parent)
        assert getattr(owner, name, module) is module, f"{info.name} is shadowed"
