"""The library does not know its front ends: no module of ``planarm`` outside the
``planarm.cli`` package imports it. Read from the source (AST), nothing is imported."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = SRC / "planarm"
CLI = "planarm.cli"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imported(tree: ast.AST, module: str, is_package: bool):
    """(node, dotted name) of every module ``tree`` imports, relative imports resolved."""
    package = module if is_package else module.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            yield node, target
            for alias in node.names:  # ``from planarm import cli`` imports a submodule
                yield node, f"{target}.{alias.name}"
        elif (isinstance(node, ast.Call) and node.args
              and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)
              and getattr(node.func, "attr", getattr(node.func, "id", None))
              in ("import_module", "__import__")):
            yield node, node.args[0].value


def _imports_cli(source: str, module: str, is_package: bool = False) -> list[str]:
    """The statements of ``source`` (module ``module``) that import :mod:`planarm.cli`."""
    tree = ast.parse(source)
    nodes = {node for node, name in _imported(tree, module, is_package)
             if name == CLI or name.startswith(CLI + ".")}
    return [f"line {n.lineno}: {ast.unparse(n)}" for n in sorted(nodes, key=lambda n: n.lineno)]


def _library_modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        if (PACKAGE / "cli") in path.parents:
            continue
        yield path


def test_the_library_is_found():
    names = {_module_name(p) for p in _library_modules()}
    assert {"planarm", "planarm.simulate", "planarm.sweep", "planarm.sweep.engines",
            "planarm.workspace"} <= names
    assert not any(n == CLI or n.startswith(CLI + ".") for n in names)


@pytest.mark.parametrize("path", list(_library_modules()),
                         ids=lambda p: str(p.relative_to(SRC)))
def test_no_library_module_imports_the_cli(path):
    found = _imports_cli(path.read_text(encoding="utf-8"), _module_name(path),
                         path.name == "__init__.py")
    assert not found, (f"{path.relative_to(SRC)} imports the command line ({', '.join(found)}); "
                       f"the CLI imports the library, never the other way round")


@pytest.mark.parametrize("source, module, is_package", [
    ("import planarm.cli", "planarm.model", False),
    ("from planarm.cli import main", "planarm.model", False),
    ("from planarm.cli._common import emit", "planarm.model", False),
    ("from planarm import cli", "planarm.model", False),
    ("from . import cli", "planarm", True),
    ("from .cli import main", "planarm.model", False),
    ("from ..cli import _common", "planarm.sweep.engines", False),
    ("from .. import cli", "planarm.sweep", True),
    ("def f():\n    from ..cli._common import emit", "planarm.report.build", False),
    ("import importlib\nimportlib.import_module('planarm.cli')", "planarm.io", False),
])
def test_the_check_sees_every_form_of_import(source, module, is_package):
    assert _imports_cli(source, module, is_package)


@pytest.mark.parametrize("source, module, is_package", [
    ("import planarm.client", "planarm.model", False),
    ("from . import climate", "planarm", True),
    ("from .cli import main", "planarm.sweep.engines", False),   # planarm.sweep.cli
    ("from ..sweep import cli", "planarm.report.build", False),
])
def test_the_check_ignores_other_modules(source, module, is_package):
    assert not _imports_cli(source, module, is_package)


def _raised_text(node: ast.Raise) -> str:
    """The literal text of the message of ``raise Error(...)``."""
    parts = []
    for sub in ast.walk(node):
        if isinstance(sub, ast.Constant) and isinstance(sub.value, str):
            parts.append(sub.value)
    return "".join(parts)


def test_no_library_error_names_a_command_line_flag():
    """Library errors speak of arguments and fields; the CLI maps flags to them."""
    import re

    bad = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if _module_name(path).startswith(CLI):
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Raise) and node.exc is not None:
                if re.search(r"(?<![\w-])--[a-z][a-z-]+", _raised_text(node)):
                    bad.append(f"{path.relative_to(SRC)}:{node.lineno}")
    assert not bad, f"library errors that name a command-line flag: {bad}"
