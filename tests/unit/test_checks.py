"""Checks, baselines and CI reports, as a specification: a check is one metric, an operator and
a number with its unit; it is refused up front when it cannot be evaluated; a failed check says
in one line by how much; a baseline survives last-bit differences and names every regression;
the JUnit file is one that a real JUnit reader parses."""

from __future__ import annotations

import math

import pytest

from quad_mj.checks import (
    Gate,
    check_metrics,
    check_rows,
    compare_rows,
    load_baseline,
    parse_check,
    parse_checks,
    parse_tolerances,
    validate_columns,
)
from quad_mj.checks.baseline import mann_whitney_worse
from quad_mj.errors import ConfigError

# ------------------------------------------------------------------ parsing


@pytest.mark.parametrize("text, metric, op, limit, unit", [
    ("rmse_z < 0.02", "rmse_z", "<", 0.02, "m"),
    ("rmse_z < 2 cm", "rmse_z", "<", 0.02, "cm"),
    ("rmse_z<2cm", "rmse_z", "<", 0.02, "cm"),
    ("z_recovery_time <= 2 s", "z_recovery_time", "<=", 2.0, "s"),
    ("z_recovery_time <= 1500 ms", "z_recovery_time", "<=", 1.5, "ms"),
    ("att_rmse_roll < 0.5 deg", "att_rmse_roll", "<", math.radians(0.5), "deg"),
    ("saturation_fraction < 5 %", "saturation_fraction", "<", 0.05, "%"),
    ("chattering_index < 10 N/s", "chattering_index", "<", 10.0, "N/s"),
    ("rmse_x >= 1e-3", "rmse_x", ">=", 1e-3, "m"),
])
def test_a_check_is_a_metric_an_operator_and_a_number_with_its_unit(text, metric, op, limit, unit):
    c = parse_check(text, aggregates=False)
    assert (c.metric, c.op, c.unit, c.agg) == (metric, op, unit, None)
    assert c.limit == pytest.approx(limit, rel=1e-15)


@pytest.mark.parametrize("text, agg, share", [
    ("max rmse_z < 5 cm", "max", None),
    ("p95 rmse_pos < 3 cm", "p95", None),
    ("median z_recovery_time < 1.5 s", "median", None),
    ("95% z_recovery_time <= 2 s", "share", 0.95),
    ("at least 95 % of z_recovery_time <= 2 s", "share", 0.95),
])
def test_sweeps_take_aggregates_over_rows(text, agg, share):
    c = parse_check(text)
    assert c.agg == agg and c.share == share and c.aggregate


@pytest.mark.parametrize("text, match", [
    ("rmse_zz < 2 cm", r"--check: unknown metric 'rmse_zz' in 'rmse_zz < 2 cm' \(did you mean 'rmse_z'\?\)"),
    ("rmse_z < 2 furlongs", r"unknown unit 'furlongs'"),
    ("rmse_z < 2 s", r"rmse_z is in m, not s"),
    ("z_recovery_time <= 2 deg", r"z_recovery_time is in s, not deg"),
    ("rmse_z about 2", r"is not a check: write METRIC OP NUMBER"),
    ("rmse_z < ", r"is not a check"),
    ("rmse_z < nan", r"is not a check"),
    ("max rmse_z < 2 cm", r"is an aggregate over sweep rows"),
    ("95% rmse_z < 2 cm", r"is an aggregate over sweep rows"),
])
def test_a_bad_check_is_one_line_naming_what_is_wrong(text, match):
    with pytest.raises(ConfigError, match=match) as e:
        parse_check(text, aggregates=False)
    assert "\n" not in str(e.value)


@pytest.mark.parametrize("items, match", [
    ("rmse_z < 2 cm", r"checks: must be a list"),
    ([5], r"checks\[0\]: a check is a string"),
    (["rmse_z < 2 cm", "bogus < 1"], r"checks\[1\]: unknown metric 'bogus'"),
    ([{"check": "rmse_z < 2 cm", "pre": "controller.name"}], r"checks\[0\]\.pre: unknown key"),
    ([{"per": "controller.name"}], r"checks\[0\]: a mapping check needs 'check:"),
    ([{"check": "max rmse_z < 2 cm", "per": 3}], r"checks\[0\]\.per: must be a column name"),
    (["101% rmse_z < 2 cm"], r"must be in \(0, 100\] %"),
    (["p101 rmse_z < 2 cm"], r"p0\.\.p100"),
    (["sum rmse_z < 2 cm"], r"unknown aggregate 'sum'"),
])
def test_a_bad_checks_section_names_the_item(items, match):
    with pytest.raises(ConfigError, match=match):
        parse_checks(items, "checks")


def test_per_and_where_columns_are_checked_before_flying():
    cs = parse_checks([{"check": "max rmse_z < 5 cm", "per": "controller.nme"}], "sweep.yaml: checks")
    with pytest.raises(ConfigError, match=r"column 'controller.nme' is not in .*did you mean 'controller.name'"):
        validate_columns(cs, ["run_id", "controller.name", "rmse_z"], "results.csv")


# ------------------------------------------------------------------ evaluating


def test_a_failed_run_check_says_by_how_much_in_the_checks_unit():
    (ok, bad, undef) = check_metrics(parse_checks(["rmse_z < 7 cm", "rmse_z < 5 cm", "z_recovery_time <= 2 s"],
                                                  "checks", aggregates=False),
                                     {"rmse_z": 0.061, "z_recovery_time": None})
    assert ok.ok and not bad.ok and not undef.ok
    assert bad.message == "rmse_z < 5 cm: rmse_z 6.1 cm >= 5 cm"
    assert undef.message == "z_recovery_time <= 2 s: z_recovery_time is undefined (needs <= 2 s)"


def test_a_boundary_value_is_judged_by_the_operator():
    c = parse_checks(["rmse_z <= 0.05", "rmse_z < 0.05"], "c", aggregates=False)
    le, lt = check_metrics(c, {"rmse_z": 0.05})
    assert le.ok and not lt.ok


ROWS = [
    {"run_id": f"r{i}", "controller.name": ctl, "rmse_z": v, "z_recovery_time": t}
    for i, (ctl, v, t) in enumerate([("a", 0.01, 1.0), ("a", 0.02, 1.5), ("a", 0.03, None), ("a", 0.04, 1.9),
                                     ("b", 0.06, 0.5), ("b", 0.07, 0.6)])
]


def test_row_checks_name_the_failing_rows():
    (o,) = check_rows(parse_checks(["rmse_z < 3.5 cm"], "c"), ROWS)
    assert not o.ok
    assert o.message == "rmse_z < 3.5 cm: 3 of 6 rows fail: r3 (4 cm), r4 (6 cm), r5 (7 cm)"


def test_aggregates_per_controller_and_where():
    checks = parse_checks([{"check": "max rmse_z < 5 cm", "per": "controller.name"},
                           {"check": "75% z_recovery_time <= 2 s", "where": {"controller.name": "a"}},
                           {"check": "median rmse_z < 2.6 cm", "where": {"controller.name": "a"}},
                           {"check": "mean rmse_z < 1 cm", "where": {"controller.name": "zzz"}}], "c")
    a, b, share, med, empty = check_rows(checks, ROWS)
    assert a.ok and a.name == "max rmse_z < 5 cm [controller.name=a]"
    assert not b.ok and b.message == "max rmse_z < 5 cm [controller.name=b]: max rmse_z 7 cm >= 5 cm"
    assert share.ok and share.value == 0.75  # the undefined recovery counts as not recovered
    assert med.ok and med.value == pytest.approx(0.025)
    assert not empty.ok and "no rows to check" in empty.message


def test_an_undefined_value_makes_a_max_undefined_and_fails():
    (o,) = check_rows(parse_checks([{"check": "max z_recovery_time <= 2 s", "where": {"controller.name": "a"}}],
                                   "c"), ROWS)
    assert not o.ok and "undefined" in o.message and "(1 of 4 rows undefined)" in o.message


# ------------------------------------------------------------------ baselines


BASE = {"run": {"rmse_z": 0.0087, "rmse_x": 0.0008, "z_recovery_time": 1.09, "samples": 20001, "duration": 20.0}}


def _perturbed(row: dict, rel: float) -> dict:
    return {k: (v * (1 + rel) if isinstance(v, float) else v) for k, v in row.items()}


def test_a_baseline_compared_with_itself_after_a_1e12_relative_perturbation_passes():
    rep = compare_rows({"run": _perturbed(BASE["run"], 1e-12)}, BASE)
    assert rep.ok and set(rep.counts()) == {"same"}


def test_a_worse_metric_beyond_tolerance_is_a_regression_and_a_better_one_is_not():
    now = dict(BASE["run"], rmse_z=0.0100, rmse_x=0.0005)
    rep = compare_rows({"run": now}, BASE)
    assert not rep.ok
    (line,) = rep.lines()
    assert line.startswith("baseline: run: rmse_z worse: 0.0087 m -> 0.01 m +0.0013 (+14.9 %)")
    assert {d.metric: d.verdict for d in rep.deltas}["rmse_x"] == "better"


def test_tolerances_per_metric_relative_or_absolute():
    now = dict(BASE["run"], rmse_z=0.0090)  # +3.4 %, +0.3 mm
    assert compare_rows({"run": now}, BASE, tolerances=parse_tolerances(["rmse_z=5%"])).ok
    assert compare_rows({"run": now}, BASE, tolerances=parse_tolerances(["rmse_z=0.5mm"])).ok
    assert not compare_rows({"run": now}, BASE, tolerances=parse_tolerances(["rmse_z=0.1mm"])).ok
    assert compare_rows({"run": now}, BASE, tolerances=parse_tolerances(["*=10%"])).ok


@pytest.mark.parametrize("item, match", [
    ("rmse_zz=5%", r"unknown metric 'rmse_zz' \(did you mean 'rmse_z'\?\)"),
    ("rmse_z=5 s", r"rmse_z is in m, not s"),
    ("rmse_z", r"is not a tolerance"),
    ("rmse_z=-1%", r"must be a finite number >= 0"),
])
def test_a_bad_tolerance_is_one_line(item, match):
    with pytest.raises(ConfigError, match=match):
        parse_tolerances([item])


def test_a_never_recovering_run_is_worse_and_a_changed_sample_count_is_a_regression():
    rep = compare_rows({"run": dict(BASE["run"], z_recovery_time=None, samples=20000)}, BASE)
    v = {d.metric: d.verdict for d in rep.deltas}
    assert v["z_recovery_time"] == "worse" and v["samples"] == "changed" and not rep.ok


def test_missing_and_extra_rows_and_metrics_are_named():
    base = {"a": {"rmse_z": 0.01, "rmse_x": 0.01}, "b": {"rmse_z": 0.01}}
    now = {"a": {"rmse_z": 0.01}, "c": {"rmse_z": 0.01}}
    rep = compare_rows(now, base)
    lines = rep.lines()
    assert "baseline: a: rmse_x is in the baseline but not in this run (metric not produced)" in lines
    assert "baseline: row 'b' is in the baseline but was not flown" in lines
    assert any(d.row == "c" and d.verdict == "extra" for d in rep.deltas)
    assert not rep.ok


def test_a_baseline_with_other_columns_compares_the_metrics_it_shares():
    base = {"r0": {"run_id": "r0", "sigma": 0.5, "rmse_z": 0.01, "some_old_column": 3.0}}
    now = {"r0": {"run_id": "r0", "sigma": 0.5, "rmse_z": 0.01, "rmse_x": 0.002}}
    rep = compare_rows(now, base)
    # the shared metric is compared; the one the baseline lacks is named as extra, not a regression
    assert rep.ok and sorted((d.metric, d.verdict) for d in rep.deltas) == [("rmse_x", "extra"), ("rmse_z", "same")]
    assert "| r0 | rmse_x |  | 0.002 m |  | extra |" in rep.table()


def test_mann_whitney_finds_a_shifted_distribution_and_not_a_permuted_one():
    base = [0.01 + 0.001 * i for i in range(30)]
    assert mann_whitney_worse(base[::-1], base) > 0.4
    assert mann_whitney_worse([x + 0.05 for x in base], base) < 1e-9
    assert mann_whitney_worse([x - 0.05 for x in base], base) > 0.99  # better is not worse
    rows = lambda xs: {f"r{i}": {"controller.name": "a", "rmse_z": x} for i, x in enumerate(xs)}  # noqa: E731
    assert compare_rows(rows(base[::-1]), rows(base), test="mannwhitney").ok
    assert not compare_rows(rows([x * 1.5 for x in base]), rows(base), test="mannwhitney").ok


def test_load_baseline_reads_runs_compares_and_sweeps(tmp_path):
    import json

    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "metrics.json").write_text(json.dumps({"rmse_z": 0.01}))
    for c in ("gftsm", "gftsm_rbf"):
        (tmp_path / "cmp" / c).mkdir(parents=True)
        (tmp_path / "cmp" / c / "metrics.json").write_text(json.dumps({"rmse_z": 0.02}))
    (tmp_path / "sw").mkdir()
    (tmp_path / "sw" / "results.csv").write_text("run_id,rmse_z,status\nx,0.01,completed\ny,,diverged\n")
    assert load_baseline(tmp_path / "run") == {"run": {"rmse_z": 0.01}}
    assert set(load_baseline(tmp_path / "cmp")) == {"gftsm", "gftsm_rbf"}
    rows = load_baseline(tmp_path / "sw" / "results.csv")
    assert rows["x"]["rmse_z"] == 0.01 and rows["y"]["rmse_z"] is None
    assert set(load_baseline(tmp_path / "sw")) == {"x", "y"}


def _file(path, text):
    path.write_text(text)
    return path


@pytest.mark.parametrize("make, match", [
    (lambda p: p / "nope", r"baseline .*nope: no such file or folder"),
    (lambda p: (p / "empty").mkdir() or p / "empty", r"not a run, compare or sweep folder"),
    (lambda p: _file(p / "m.json", "[1, 2]"), r"not a metrics.json \(not a JSON object\)"),
    (lambda p: _file(p / "bad.json", "{"), r"not a metrics.json \(JSONDecodeError"),
    (lambda p: _file(p / "r.csv", "hello"), r"baseline .*r.csv"),
])
def test_a_missing_or_foreign_baseline_is_one_line(tmp_path, make, match):
    with pytest.raises(ConfigError, match=match):
        load_baseline(make(tmp_path))


# ------------------------------------------------------------------ reports


def _gate() -> Gate:
    g = Gate("quad-mj run --check 'rmse_z < 5 cm'")
    g.flight("gftsm_rbf", True, "tracked", 0.21)
    g.flight("gftsm", False, "lost at t = 8.2 s: |e| > 0.5 m for 1 s", 0.19)
    g.checks(check_metrics(parse_checks(["rmse_z < 5 cm", "rmse_z < 1 cm"], "c", aggregates=False),
                           {"rmse_z": 0.02}, "gftsm_rbf"))
    g.set_baseline(compare_rows({"run": dict(BASE["run"], rmse_z=0.02)}, BASE, source="base/"))
    return g


def test_the_junit_file_parses_with_a_real_junit_reader(tmp_path):
    junitparser = pytest.importorskip("junitparser")
    path = _gate().write_junit(tmp_path / "junit.xml")
    xml = junitparser.JUnitXml.fromfile(str(path))
    suites = {s.name: s for s in xml}
    assert set(suites) == {"quad-mj.flight", "quad-mj.check", "quad-mj.baseline"}
    assert (suites["quad-mj.flight"].tests, suites["quad-mj.flight"].failures) == (2, 1)
    cases = {c.name: c for s in xml for c in s}
    lost = cases["gftsm"]
    assert not lost.is_passed and lost.result[0].message == "gftsm: lost at t = 8.2 s: |e| > 0.5 m for 1 s"
    assert cases["gftsm_rbf: rmse_z < 5 cm"].is_passed
    assert cases["gftsm_rbf: rmse_z < 1 cm"].result[0].message == "gftsm_rbf: rmse_z < 1 cm: rmse_z 2 cm >= 1 cm"
    assert "rmse_z worse" in cases["baseline run"].result[0].message


def test_the_summary_goes_to_the_file_github_names(tmp_path, monkeypatch):
    f = tmp_path / "summary.md"
    f.write_text("# earlier step\n")
    monkeypatch.setenv("GITHUB_STEP_SUMMARY", str(f))
    g = _gate()
    g.figures = [tmp_path / "figs" / "fig6_position.png"]
    assert g.write_summary() == f
    text = f.read_text()
    assert text.startswith("# earlier step\n## quad-mj: FAILED (3 of 5)")
    assert "- gftsm: lost at t = 8.2 s" in text and "[fig6_position.png](figs/fig6_position.png)" in text
    assert "| run | rmse_z | 0.0087 m | 0.02 m |" in text
    monkeypatch.delenv("GITHUB_STEP_SUMMARY")
    assert g.write_summary() is None


def test_a_flight_whose_verdict_got_worse_is_a_regression_and_words_are_not_checks():
    base = {"r": {"verdict": "tracked", "verdict_text": "tracked: ...", "rmse_z": 0.01}}
    rep = compare_rows({"r": {"verdict": "lost", "verdict_text": "lost at t = 3 s", "rmse_z": 0.01}}, base)
    assert not rep.ok and rep.lines() == ["baseline: r: the flight's verdict worse: tracked -> lost"]
    assert "| r | verdict | tracked | lost |  | worse |" in rep.table()  # the words, not 'undefined'
    assert compare_rows({"r": dict(base["r"])}, base).ok
    for word in ("verdict < 1", "lost_at > 5 s"):
        with pytest.raises(ConfigError, match="unknown metric"):
            parse_check(word)
    never_lost = compare_rows({"r": {"verdict": "tracked", "lost_at": None}}, {"r": {"verdict": "tracked",
                                                                                 "lost_at": None}})
    assert [d.metric for d in never_lost.deltas] == ["verdict"]
