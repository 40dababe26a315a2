"""The CI recipe of docs/ci.md, run as a CI job would run it (no CI service is reachable here):
examples/ci/check.sh passes against its baseline, fails against a better one with the regression
named, writes a JUnit file a JUnit reader parses and a job summary; both workflows run that script."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

pytestmark = pytest.mark.slow  # builds or starts whole processes (README 'Tests': the tiers)

ROOT = Path(__file__).resolve().parents[2]
CI = ROOT / "examples" / "ci"


def _recipe(tmp_path: Path, baseline: Path) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k != "GITHUB_STEP_SUMMARY"}
    env.update(OUT=str(tmp_path / "ci"), BASELINE=str(baseline), QUAD_MJ=str(Path(sys.executable).parent / "quad-mj"))
    return subprocess.run(["bash", str(CI / "check.sh")], capture_output=True, text=True, env=env, timeout=600)


def test_the_recipe_passes_against_its_baseline_and_fails_against_a_better_one(tmp_path):
    ok = _recipe(tmp_path / "a", CI / "baseline")
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert "4 tracked, 0 lost" in ok.stdout and "baseline " in ok.stdout and " worse" not in ok.stdout
    junitparser = pytest.importorskip("junitparser")
    xml = junitparser.JUnitXml.fromfile(str(tmp_path / "a" / "ci.junit.xml"))
    assert sum(s.tests for s in xml) == 4 + 3 + 4 and sum(s.failures for s in xml) == 0
    assert (tmp_path / "a" / "ci.summary.md").read_text().startswith("## quad-mj: passed")

    bad = _recipe(tmp_path / "b", ROOT / "tests" / "data" / "ci_better_baseline")
    assert bad.returncode == 1, bad.stdout + bad.stderr
    assert bad.stdout.count(": rmse_z worse: ") == 4
    xml = junitparser.JUnitXml.fromfile(str(tmp_path / "b" / "ci.junit.xml"))
    failed = [c.name for s in xml for c in s if not c.is_passed]
    assert len(failed) == 4 and all(n.startswith("baseline ") for n in failed)


def test_both_workflows_run_the_recipe_and_keep_its_reports():
    gh = yaml.safe_load((CI / "github-actions.yml").read_text())
    steps = gh["jobs"]["gate"]["steps"]
    runs = " ".join(s.get("run", "") for s in steps)
    assert "pip install ." in runs and "bash examples/ci/check.sh" in runs
    assert any(s.get("uses", "").startswith("actions/cache@") for s in steps)
    assert "QUAD_MJ_CACHE_DIR" in gh["jobs"]["gate"]["env"]
    gl = yaml.safe_load((CI / "gitlab-ci.yml").read_text())["quad-mj"]
    assert "OUT=runs/ci bash examples/ci/check.sh" in gl["script"]
    assert gl["artifacts"]["reports"]["junit"] == "runs/ci.junit.xml"
