"""The package's shape: layers that import downwards only, no import cycles, small modules.

The contract is pyproject's ``[tool.importlinter]`` (import-linter's ``layers`` and
``acyclic_siblings``). import-linter reads a package from one folder, so it runs on a copy laid
out as the wheel installs it: ``quad_mj/`` with ``controllers/`` and ``apps/`` inside.
"""

from __future__ import annotations

import importlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SOURCES = {"quad_mj": ROOT / "src" / "quad_mj", "quad_mj.controllers": ROOT / "controllers",
           "quad_mj.apps": ROOT / "apps"}
MAX_LINES = 600
MAX_STUDIES_LINES = 500
LINT = Path(sys.executable).parent / "lint-imports"

pytest.importorskip("importlinter", reason="import-linter is not installed (pip install 'quad-mj[test]')")


def modules() -> list[tuple[str, Path]]:
    """(dotted name, file) of every module of the package."""
    out = []
    for pkg, folder in SOURCES.items():
        for f in sorted(folder.rglob("*.py")):
            rel = f.relative_to(folder).with_suffix("").parts
            if "__pycache__" in rel:
                continue
            parts = [p for p in rel if p != "__init__"]
            out.append((".".join([pkg, *parts]), f))
    return out


def wheel_tree(tmp: Path) -> Path:
    """A copy of the package laid out as installed; returns the folder to put on sys.path."""
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    shutil.copytree(SOURCES["quad_mj"], tmp / "quad_mj", ignore=ignore)
    shutil.copytree(SOURCES["quad_mj.controllers"], tmp / "quad_mj" / "controllers", ignore=ignore)
    shutil.copytree(SOURCES["quad_mj.apps"], tmp / "quad_mj" / "apps", ignore=ignore)
    return tmp


def lint(tree: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    return subprocess.run([str(LINT), str(ROOT / "pyproject.toml"), "--no-cache"], cwd=tree, env=env,
                          capture_output=True, text=True, timeout=300)


def test_the_layers_hold_and_no_package_has_an_import_cycle(tmp_path: Path) -> None:
    r = lint(wheel_tree(tmp_path))
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-2000:]
    assert "2 kept, 0 broken" in r.stdout


def test_an_upward_import_breaks_the_layers(tmp_path: Path) -> None:
    tree = wheel_tree(tmp_path)
    f = tree / "quad_mj" / "vehicle" / "mixer.py"
    f.write_text(f.read_text() + "\nfrom quad_mj.studies import sweeps  # noqa\n")
    r = lint(tree)
    assert r.returncode != 0 and "quad_mj.vehicle is not allowed to import quad_mj.studies" in r.stdout, r.stdout


def test_a_cycle_between_siblings_breaks_the_contract(tmp_path: Path) -> None:
    tree = wheel_tree(tmp_path)  # analysis.metrics imports analysis.results; the reverse closes a cycle
    f = tree / "quad_mj" / "analysis" / "results.py"
    f.write_text(f.read_text() + "\nfrom quad_mj.analysis import metrics  # noqa\n")
    r = lint(tree)
    assert r.returncode != 0 and "No cycles are allowed in quad_mj.analysis" in r.stdout, r.stdout


@pytest.mark.parametrize(("name", "path"), modules(), ids=[n for n, _ in modules()])
def test_every_module_imports(name: str, path: Path) -> None:
    """Every module imports on its own (a name dropped from a re-export fails here, not in a run)."""
    if name.endswith("__main__"):
        pytest.skip("runs the program when imported")
    if name.startswith("quad_mj.gym"):
        pytest.importorskip("gymnasium", reason="the gym extra is not installed")
    importlib.import_module(name)


@pytest.mark.parametrize(("name", "path"), modules(), ids=[n for n, _ in modules()])
def test_every_module_is_under_600_lines_and_sweeps_under_500(name: str, path: Path) -> None:
    n = len(path.read_text().splitlines())
    cap = MAX_STUDIES_LINES if name.startswith("quad_mj.studies") else MAX_LINES
    assert n < cap, f"{path.relative_to(ROOT)}: {n} lines (under {cap})"


@pytest.mark.parametrize("old", sorted(__import__("quad_mj._moved", fromlist=["MOVED"]).MOVED))
def test_an_old_flat_path_still_imports_as_the_moved_module_with_a_warning(old: str) -> None:
    """quad-mj 0.1's module paths (CHANGELOG.md, "Moved") give the same module object, and say where it went."""
    import sys
    import warnings

    from quad_mj._moved import MOVED

    sys.modules.pop(old, None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mod = importlib.import_module(old)
    assert mod is importlib.import_module(MOVED[old])
    assert mod.__spec__.name == MOVED[old]  # the shared module keeps its own spec
    assert any(issubclass(w.category, DeprecationWarning) and MOVED[old] in str(w.message) for w in caught)
