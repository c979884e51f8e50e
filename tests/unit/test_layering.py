"""Layering of the whole package, from the rules each package states in its ``__init__`` docstring.

Every package of ``src/skyemu`` ends its docstring with ``Layer: may import a, b, c.`` (or ``nothing``): the
other skyemu packages its modules may import at run time (imports under ``if TYPE_CHECKING:`` are for type
hints only and do not count). A package without such a line may import anything but the CLI. Extension
modules (``<package>.extension`` and ``<package>.<sub>.extension``, found by name by the extension loader,
never imported statically) may also import ``sim``: they are the wiring between a package and a run. On top:
the package-level import graph (without those wiring edges) has no cycle.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src" / "skyemu"
#: top-level modules (not packages) and what they may import
MODULE_RULES = {
    "frames": set(),
    "cli": None,
    "__main__": {"cli"},
    "skyemu": {"campaigns", "scenario", "sim"},
    "provenance": {"scenario"},
}
RULE = re.compile(r"Layer: may import ([^.]*)\.")


def _unit(module: str) -> str:
    """The package (or top-level module) a dotted skyemu module belongs to."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "skyemu"


def _modules() -> dict[str, Path]:
    out = {}
    for f in SRC.rglob("*.py"):
        parts = f.relative_to(SRC.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = f
    return out


def _runtime_imports(path: Path) -> set[str]:
    """skyemu modules / packages imported by ``path`` outside ``if TYPE_CHECKING:`` blocks."""
    tree = ast.parse(path.read_text())
    typing_only: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            typing_only |= {id(n) for n in ast.walk(node)}
    out: set[str] = set()
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == "skyemu"}
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            if node.module == "skyemu":  # from skyemu import behaviors (not: from skyemu import __version__)
                out |= {f"skyemu.{a.name}" for a in node.names if _is_module(a.name)}
            elif node.module.startswith("skyemu."):
                out.add(node.module)
    return out


def _is_module(name: str) -> bool:
    """Whether ``skyemu.<name>`` is a package or module (not an attribute of the top package)."""
    return (SRC / name / "__init__.py").exists() or (SRC / f"{name}.py").exists()


def _rules() -> dict[str, set[str] | None]:
    rules: dict[str, set[str] | None] = dict(MODULE_RULES)
    for init in SRC.glob("*/__init__.py"):
        doc = ast.get_docstring(ast.parse(init.read_text())) or ""
        m = RULE.search(" ".join(doc.split()))
        if m is None:
            rules[init.parent.name] = None
            continue
        names = {n.strip() for n in m.group(1).replace(" and ", ",").split(",")} - {"", "nothing"}
        rules[init.parent.name] = names
    return rules


def _is_wiring(module: str, target: str) -> bool:
    """An extension module importing the simulation package (allowed: loaded by name, see above)."""
    return module.rsplit(".", 1)[-1] == "extension" and target == "sim"


def _graph() -> dict[str, dict[str, set[str]]]:
    """unit -> imported unit -> importing modules (wiring edges of extension modules left out)."""
    g: dict[str, dict[str, set[str]]] = {}
    for mod, path in _modules().items():
        a = _unit(mod)
        for imp in _runtime_imports(path):
            b = _unit(imp)
            if b != a and not _is_wiring(mod, b):
                g.setdefault(a, {}).setdefault(b, set()).add(mod)
    return g


RULES = _rules()
GRAPH = _graph()


def test_every_shipped_package_states_its_layer():
    shipped = {"analysis", "behaviors", "control", "dynamics", "ext", "model", "net", "scenario", "sensors",
               "sim", "viewer"}  # fmt: skip
    missing = sorted(p for p in shipped if RULES.get(p) is None)
    assert not missing, f"add 'Layer: may import ...' to the docstring of: {missing}"
    for unit, allowed in RULES.items():
        if allowed:
            unknown = allowed - set(RULES)
            assert not unknown, f"{unit}: the rule names unknown packages {sorted(unknown)}"


@pytest.mark.parametrize("unit", sorted(GRAPH))
def test_imports_follow_the_stated_rule(unit):
    allowed = RULES.get(unit)
    for target, importers in sorted(GRAPH[unit].items()):
        ok = (target != "cli" or unit == "__main__") if allowed is None else target in allowed
        assert ok, f"{unit} may not import {target} (imported by {', '.join(sorted(importers))})"


def test_no_package_level_import_cycle():
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(u: str) -> None:
        state[u] = 1
        path.append(u)
        for v in sorted(GRAPH.get(u, {})):
            if state.get(v) == 1:
                cycle = [*path[path.index(v) :], v]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if state.get(v) is None:
                visit(v)
        path.pop()
        state[u] = 2

    for u in sorted(GRAPH):
        if state.get(u) is None:
            visit(u)


def test_the_checker_sees_function_level_imports_and_ignores_type_checking(tmp_path):
    f = tmp_path / "m.py"
    f.write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from skyemu.viewer import x\n"
        "def g():\n    from skyemu.sim.clock import Pacer\nfrom skyemu import behaviors\n"
    )
    assert _runtime_imports(f) == {"skyemu.sim.clock", "skyemu.behaviors"}
    assert _is_wiring("skyemu.net.simnet.extension", "sim") and not _is_wiring(
        "skyemu.net.simnet.network", "sim"
    )
