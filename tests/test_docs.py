"""The README is part of the specification: its commands, formats and examples must hold."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from quad_mj.analysis.metrics import METRIC_DOCS
from quad_mj.analysis.results import LOG_FIELDS

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_the_first_lines_give_the_two_commands_and_they_exist():
    head = "\n".join(README.splitlines()[:8])
    assert "./scripts/view.sh" in head and "./scripts/test.sh" in head
    for s in ("scripts/view.sh", "scripts/test.sh", "scripts/setup.sh"):
        assert (ROOT / s).is_file()
    ci = (ROOT / ".ci" / "run").read_text()
    assert "scripts/test.sh" in ci  # CI runs the README's test command


def test_the_view_script_starts_the_viewer_on_the_default_scenario():
    assert "quad-mj view" in (ROOT / "scripts" / "view.sh").read_text()


@pytest.mark.parametrize("key", sorted(LOG_FIELDS))
def test_every_log_field_is_documented(key):
    assert f"| `{key}` |" in README


@pytest.mark.parametrize("key", sorted(METRIC_DOCS))
def test_every_metric_is_documented(key):
    assert f"| `{key}` |" in README


def _example(name: str) -> str:
    m = re.search(r"```python\n# " + re.escape(name) + r"\n(.*?)```", README, re.S)
    assert m, f"README has no python example starting '# {name}'"
    return m.group(1)


def test_the_custom_controller_example_runs_through_the_cli(tmp_path):
    (tmp_path / "my_ctrl.py").write_text(_example("my_ctrl.py"))
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "quad_mj.apps.cli", "run", "--quiet", "--out", str(out),
           "--set", f"controller.module={tmp_path / 'my_ctrl.py'}", "--set", "controller.name=pd",
           "--set", "trajectory.kind=hover", "--set", "sim.duration=4", "--set", "disturbance.enabled=false",
           "--set", "events.mass_drop.enabled=false", "--set", "sim.initial_position=[0,0,1]"]
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["rmse_z"] < 0.01 and m["diverged"] is False


def test_a_bad_params_key_for_the_custom_controller_is_a_config_error(tmp_path):
    (tmp_path / "my_ctrl.py").write_text(_example("my_ctrl.py"))
    cmd = [sys.executable, "-m", "quad_mj.apps.cli", "run", "--quiet", "--out", str(tmp_path / "x"),
           "--set", f"controller.module={tmp_path / 'my_ctrl.py'}", "--set", "controller.name=pd",
           "--set", "controller.params.kpp=3"]
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2
    assert "controller.params.kpp: unknown key (did you mean 'controller.params.kp'?)" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


def test_the_readme_gives_the_number_of_tests_this_run_collected(request):
    """The README's test count is the suite's: checked whenever the whole suite is collected (no -m,
    -k or file arguments), as ./scripts/test.sh and CI run it."""
    cfg = request.config
    whole = not cfg.option.markexpr and not cfg.option.keyword and all(
        Path(a).resolve() == ROOT / "tests" for a in cfg.args)
    if not whole:
        pytest.skip("only a part of the suite is collected")
    m = re.search(r"\*\*([\d,]+) tests\*\*", README)
    assert m, "README 'Tests' gives no '**N tests**'"
    assert int(m[1].replace(",", "")) == len(request.session.items)
