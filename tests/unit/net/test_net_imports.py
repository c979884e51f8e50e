"""The channel library imports only NumPy, the standard library and its sibling modules."""

import ast
import sys
from pathlib import Path

import pytest

NET = Path(__file__).resolve().parents[3] / "src" / "skyemu" / "net"
MODULES = ["channel", "propagation", "per", "los", "radio", "mac", "linkbudget"]
SIBLINGS = set(MODULES)


@pytest.mark.parametrize("name", MODULES)
def test_only_numpy_stdlib_and_siblings(name):
    tree = ast.parse((NET / f"{name}.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots = [alias.name.split(".")[0] for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative import: must be a sibling channel module
                assert node.module in SIBLINGS, f"{name}: from .{node.module}"
                continue
            roots = [node.module.split(".")[0]]
        else:
            continue
        for root in roots:
            assert root == "numpy" or root in sys.stdlib_module_names, f"{name} imports {root}"
