"""``quad-mj compare`` over any set of registered controllers: one run folder, one report column
and one line in each comparison figure per controller; bad --controllers exit 2, nothing written."""

from __future__ import annotations

from pathlib import Path

import pytest

from quad_mj.apps.cli import main

SHORT = ["--set", "sim.duration=1.0", "--set", "events.mass_drop.time=0.5", "--quiet"]
FOUR = ["gftsm_rbf", "gftsm", "pid", "se3"]


@pytest.mark.slow
def test_compare_takes_the_paper_pair_and_the_baselines(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                        small_figures: None):
    out = tmp_path / "cmp"
    assert main(["compare", "--controllers", ",".join(FOUR), "--out", str(out), *SHORT]) == 0
    header = capsys.readouterr().out.splitlines()[0].split()
    assert header == ["metric", "unit", *FOUR]
    report = (out / "report.md").read_text()
    assert f"| metric | unit | {' | '.join(FOUR)} |" in report
    for n in FOUR:
        assert f"\n- {n}: tracked: |e| <= 0.5 m (max " in report
    for n in FOUR:
        assert (out / n / "metrics.json").is_file() and (out / n / "config.yaml").read_text().count(f"name: {n}") == 1
    figs = sorted(p.name for p in out.glob("*.png"))
    assert [f for f in figs if "attitude" in f] == ["fig8_attitude_gftsm_rbf.png", "fig9_attitude_gftsm.png",
                                                    "fig9_attitude_pid.png", "fig9_attitude_se3.png"]


@pytest.mark.slow
def test_comparison_figures_draw_one_line_per_controller(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """Every stacked figure gets one series per controller (plus the reference where it has one)."""
    from quad_mj.analysis import figures

    seen: dict[str, list[str]] = {}

    def spy(path, title, ylabels, lines, *a, **kw):  # records the series; drawing them is not what is checked
        seen[Path(path).name] = [ln[0] for ln in lines]
        return Path(path)

    monkeypatch.setattr(figures, "_stacked", spy)
    assert main(["compare", "--controllers", "pid,se3,gftsm", "--out", str(tmp_path / "c"), *SHORT]) == 0
    assert seen["fig6_position.png"] == ["PID", "SE(3)", "GFTSM", "reference"]
    for name in ("fig7_position_error.png", "fig10_control_inputs.png", "fig10b_rotor_thrusts.png"):
        assert seen[name] == ["PID", "SE(3)", "GFTSM"]


@pytest.mark.parametrize("arg, msg", [
    # 'pidd', not 'pdi': a test_runner test registers a 'pd' that is as close to 'pdi' (one process runs both)
    ("gftsm_rbf,pidd", "--controllers: unknown controller 'pidd' (did you mean 'pid'?)"),
    ("pid,,se3", "--controllers: empty name in 'pid,,se3'"),
    ("se3,pid,se3", "--controllers: 'se3' is listed twice"),
])
def test_bad_controller_lists_exit_2_and_write_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str], arg, msg):
    out = tmp_path / "cmp"
    assert main(["compare", "--controllers", arg, "--out", str(out), *SHORT]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("quad-mj: error: " + msg), err
    assert not out.exists() and not list(tmp_path.iterdir())
