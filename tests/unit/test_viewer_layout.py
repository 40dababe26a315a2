"""The viewer package's shape: small modules, each documented, using only public APIs.

The viewer drives :class:`~quad_mj.sim.simulation.Simulation` through its public API only (the
Simulation's internals may change under it); these checks read the sources, nothing runs.
"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PKG = ROOT / "apps" / "viewer"
MODULES = sorted(PKG.glob("*.py"))
MAX_LINES = 400


def test_the_package_has_its_parts():
    names = {p.stem for p in MODULES}
    assert {"__init__", "__main__", "app", "actions", "commands", "loop", "scene", "panel", "plots", "readout",
            "track", "settings"} <= names
    assert not (ROOT / "apps" / "viewer.py").exists()  # the package, not a module beside it


def viewer_imports() -> dict[str, set[str]]:
    """Module -> the viewer modules it imports (relative or absolute, at any depth, type hints included)."""
    out: dict[str, set[str]] = {}
    names = {p.stem for p in MODULES}
    for p in MODULES:
        deps: set[str] = set()
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.ImportFrom):
                mod = node.module or ""
                if node.level == 1 and mod:
                    deps.add(mod.split(".")[0])
                elif node.level == 1:
                    deps |= {a.name for a in node.names if a.name in names}
                elif mod.startswith("quad_mj.apps.viewer."):
                    deps.add(mod.split(".")[3])
        out[p.stem] = deps - {p.stem}
    return out


def test_the_viewer_imports_point_one_way():
    """No module imports the app, nor a module that imports it (type hints included): the panel and
    the loop receive what they need (mjlab's viewer/base.py: one-way dependencies); no cycle at all."""
    graph = viewer_imports()
    assert not [m for m, deps in graph.items() if "app" in deps and m not in ("__init__", "__main__")]
    state: dict[str, int] = {}

    def visit(m: str, path: list[str]) -> None:
        if state.get(m) == 1:
            raise AssertionError(f"import cycle in apps/viewer: {' -> '.join([*path, m])}")
        if state.get(m) == 2:
            return
        state[m] = 1
        for d in sorted(graph.get(m, ())):
            visit(d, [*path, m])
        state[m] = 2

    for m in sorted(graph):
        visit(m, [])


def test_the_cycle_check_finds_a_cycle(monkeypatch):
    """The check above fails on a back-import (the viewer's old panel -> app, under TYPE_CHECKING)."""
    real = viewer_imports()
    monkeypatch.setitem(globals(), "viewer_imports", lambda: {**real, "panel": real["panel"] | {"app"}})
    with pytest.raises(AssertionError):
        test_the_viewer_imports_point_one_way()


@pytest.mark.parametrize("path", MODULES, ids=lambda p: p.name)
def test_every_module_is_small_and_has_a_docstring(path):
    n = len(path.read_text().splitlines())
    assert n <= MAX_LINES, f"apps/viewer/{path.name}: {n} lines (at most {MAX_LINES})"
    assert ast.get_docstring(ast.parse(path.read_text())), f"apps/viewer/{path.name}: no module docstring"


def private_uses(source: str) -> list[str]:
    """Every use of another object's private attribute in ``source``: ``x._name`` with x not
    ``self``, ``getattr(x, "_name")``, and ``from quad_mj... import _name`` (dunders are fine)."""

    def private(name: str) -> bool:
        return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))

    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Attribute) and private(node.attr):
            if not (isinstance(node.value, ast.Name) and node.value.id == "self"):
                out.append(f"line {node.lineno}: {ast.unparse(node)}")
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ("getattr", "setattr")
              and len(node.args) >= 2 and isinstance(node.args[1], ast.Constant)
              and isinstance(node.args[1].value, str) and private(node.args[1].value)):
            out.append(f"line {node.lineno}: {ast.unparse(node)}")
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("quad_mj"):
            out += [f"line {node.lineno}: import {a.name}" for a in node.names if private(a.name)]
        elif isinstance(node, ast.keyword) and node.arg is not None and private(node.arg):
            out.append(f"line {node.lineno}: {node.arg}=")  # Simulation(_like=...)
    return out


def test_the_private_use_check_finds_what_it_looks_for():
    bad = ("sim._buf[0]\nself.sims[0]._cols\ngetattr(tr.sim, '_clock')\nfrom quad_mj.sim.simulation import _count\n"
           "Simulation(cfg, _like=other)\n")
    assert len(private_uses(bad)) == 5
    assert private_uses("self._clock = 0\nx.__class__\nsim.log_rows(idx)\n") == []


@pytest.mark.parametrize("path", MODULES, ids=lambda p: p.name)
def test_the_viewer_uses_no_private_attribute_of_simulation_or_anything_else(path):
    src = path.read_text()
    assert not re.search(r"\b(sim|sims|simulation)\s*(\[[^\]]*\])?\s*\._", src), f"apps/viewer/{path.name}"
    assert private_uses(src) == [], f"apps/viewer/{path.name}: {private_uses(src)}"


def test_every_apps_package_is_listed_for_the_wheel():
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    for init in (ROOT / "apps").rglob("__init__.py"):
        rel = init.parent.relative_to(ROOT / "apps").parts
        assert ".".join(("quad_mj", "apps", *rel)) in listed, f"{init.parent} is not in pyproject.toml's packages"


def test_the_startup_checks_import_nothing_heavy():
    """``quad-mj view`` checks --host/--port before loading viser or MuJoCo (a bad one fails fast)."""
    code = ("import sys, quad_mj.serving; "
            "print(sorted(m for m in ('viser', 'mujoco', 'quad_mj.sim.simulation') if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == "[]"
