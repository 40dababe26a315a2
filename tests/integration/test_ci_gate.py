"""The CI gate on the command line (docs/ci.md): exit 0 all good, 1 a check failed, a flight was lost
or diverged or a metric regressed against the baseline, 2 bad input (one line, nothing flown or
written); checks from the config, the sweep spec and --check; JUnit a real reader parses; the job
summary goes where GitHub says."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from quad_mj.apps.cli import main

SHORT = ["--set", "sim.duration=4", "--set", "events.mass_drop.time=2.5"]


def _run(tmp_path: Path, name: str, *args: str) -> int:
    return main(["run", "--quiet", *SHORT, "--out", str(tmp_path / name), *args])


@pytest.fixture(scope="module")
def base_run(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("gate")
    assert main(["run", "--quiet", *SHORT, "--out", str(d / "base")]) == 0
    return d / "base"


def test_a_passing_and_a_failing_check(tmp_path, capsys, base_run):
    assert _run(tmp_path, "a", "--check", "rmse_z < 5 cm", "--junit", str(tmp_path / "a.xml")) == 0
    assert _run(tmp_path, "b", "--check", "rmse_z < 5 cm", "--check", "rmse_x < 1e-9 m") == 1
    out = capsys.readouterr().out
    assert "check failed: rmse_x < 1e-9 m: rmse_x " in out and "rmse_z < 5 cm" not in out.split("check failed")[-1]
    assert (tmp_path / "b" / "metrics.json").is_file()  # the run is kept: the check judged it, it did not abort it


def test_checks_in_the_config(tmp_path):
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text(yaml.safe_dump({"checks": ["rmse_z < 1e-9 m"]}))
    assert main(["run", str(cfg), "--quiet", *SHORT, "--out", str(tmp_path / "a")]) == 1
    cfg.write_text(yaml.safe_dump({"checks": ["rmse_zz < 1 cm"]}))
    with pytest.raises(Exception) as e:
        from quad_mj.config import load_config

        load_config(cfg)
    assert "cfg.yaml: checks[0]: unknown metric 'rmse_zz'" in str(e.value) and "did you mean 'rmse_z'" in str(e.value)


@pytest.mark.parametrize("args, msg", [
    (["--check", "rmse_zz < 2 cm"], "quad-mj: error: --check: unknown metric 'rmse_zz' in 'rmse_zz < 2 cm' "
                                    "(did you mean 'rmse_z'?)"),
    (["--check", "max rmse_z < 2 cm"], "is an aggregate over sweep rows"),
    (["--baseline", "NOPE"], "baseline NOPE: no such file or folder"),
    (["--tol", "rmse_z=5%"], "--tol: only with --baseline"),
    (["--junit", "/nonexistent/dir/j.xml"], "--junit /nonexistent/dir/j.xml: no such folder"),
])
def test_bad_gate_input_is_exit_2_before_anything_flies(tmp_path, capsys, args, msg):
    assert _run(tmp_path, "r", *args) == 2
    err = capsys.readouterr().err.strip()
    assert msg in err and "\n" not in err
    assert not (tmp_path / "r").exists()


def test_a_baseline_compared_with_itself_passes_and_a_regression_fails(tmp_path, capsys, base_run):
    assert _run(tmp_path, "same", "--baseline", str(base_run)) == 0
    out = capsys.readouterr().out
    assert "baseline " in out and " worse" not in out and (tmp_path / "same" / "baseline.md").is_file()
    # a baseline 10 % better in rmse_z than this flight: a regression, named with its numbers
    m = json.loads((base_run / "metrics.json").read_text())
    better = tmp_path / "better"
    better.mkdir()
    (better / "metrics.json").write_text(json.dumps({**m, "rmse_z": m["rmse_z"] * 0.9}))
    assert _run(tmp_path, "worse", "--baseline", str(better)) == 1
    assert "baseline: run: rmse_z worse: " in capsys.readouterr().out
    assert _run(tmp_path, "tol", "--baseline", str(better), "--tol", "rmse_z=20%") == 0


@pytest.mark.slow
def test_compare_judges_each_controller(tmp_path, capsys, monkeypatch):
    from quad_mj.analysis import figures

    monkeypatch.setattr(figures, "comparison_figures", lambda *a, **kw: [])  # not looked at here (test_compare.py)
    junit = tmp_path / "j.xml"
    rc = main(["compare", "--quiet", *SHORT, "--out", str(tmp_path / "c"), "--check", "rmse_z < 3 cm",
               "--junit", str(junit)])
    out = capsys.readouterr().out
    assert rc == 1 and "check failed: gftsm: rmse_z < 3 cm" in out  # GFTSM's steady offset (README claims)
    junitparser = pytest.importorskip("junitparser")
    cases = {c.name: c for s in junitparser.JUnitXml.fromfile(str(junit)) for c in s}
    assert cases["gftsm_rbf: rmse_z < 3 cm"].is_passed and not cases["gftsm: rmse_z < 3 cm"].is_passed
    assert cases["gftsm_rbf"].is_passed and cases["gftsm"].is_passed  # both flights tracked


def _sweep(tmp_path: Path, checks: list) -> Path:
    spec = {"base": "paper", "set": {"sim.duration": 4.0, "events.mass_drop.time": 2.5},
            "repeat_over": {"controller.name": ["gftsm_rbf", "gftsm"]}, "checks": checks}
    p = tmp_path / "sweep.yaml"
    p.write_text(yaml.safe_dump(spec))
    return p


def test_a_sweep_with_aggregate_checks_per_controller(tmp_path, capsys, monkeypatch):
    summary = tmp_path / "summary.md"
    monkeypatch.setenv("GITHUB_STEP_SUMMARY", str(summary))
    p = _sweep(tmp_path, [{"check": "max rmse_z < 3 cm", "per": "controller.name"}])
    assert main(["sweep", str(p), "--out", str(tmp_path / "o"), "--quiet", "--workers", "1"]) == 1
    out = capsys.readouterr().out
    assert "check failed: max rmse_z < 3 cm [controller.name=gftsm]: max rmse_z " in out
    assert "[controller.name=gftsm_rbf]" not in out.split("check failed")[-1]
    text = summary.read_text()
    assert text.startswith("## quad-mj: FAILED (1 of 4)") and "quad-mj sweep" in text
    # the same folder against itself as the baseline, with a check it passes
    p2 = _sweep(tmp_path, ["max rmse_z < 10 cm"])
    assert main(["sweep", str(p2), "--out", str(tmp_path / "o2"), "--quiet", "--workers", "1",
                 "--baseline", str(tmp_path / "o"), "--junit", str(tmp_path / "j.xml")]) == 0


@pytest.mark.parametrize("checks, msg", [
    (["bogus < 1"], "sweep.yaml: checks[0]: unknown metric 'bogus'"),
    ([{"check": "max rmse_z < 3 cm", "per": "controller.nme"}],
     "sweep.yaml: checks[0]: column 'controller.nme' is not in results.csv (did you mean 'controller.name'?)"),
])
def test_a_bad_sweep_check_is_refused_before_the_folder_is_made(tmp_path, capsys, checks, msg):
    p = _sweep(tmp_path, checks)
    assert main(["sweep", str(p), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    assert msg in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
