"""Parameter sweeps and Monte Carlo: spec parsing, expansion, results.csv, resume, executors, plots.

Runs are short (sim.duration 3 s) so the whole file takes a few seconds.
"""

from __future__ import annotations

import csv
import json
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest
import yaml

from quad_mj.analysis.metrics import METRIC_DOCS
from quad_mj.errors import ConfigError, QuadMjError
from quad_mj.studies import execute as execute_mod
from quad_mj.studies import spec as spec_mod
from quad_mj.studies import sweeps as sw
from quad_mj.studies.executors import LocalExecutor, RayExecutor

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
FAST = {"sim.duration": 3.0, "events.mass_drop.time": 1.5}

BOOM = '''
from quad_mj.controllers.base import Controller, register


@register("boom")
class Boom(Controller):
    """Flies like nothing for 0.1 s, then raises."""

    def reset(self) -> None:
        pass

    def update(self, t, state, ref) -> None:
        if t > 0.1:
            raise RuntimeError("boom at t > 0.1")
'''


def write_sweep(tmp_path: Path, data: dict, name: str = "sweep.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def strip_time(rows: list[dict]) -> list[dict]:
    """Rows without the wall time, sorted by run id (for comparing executors)."""
    return sorted(({k: v for k, v in r.items() if k != "wall_time_s"} for r in rows), key=lambda r: r["run_id"])


MC = {
    "set": FAST,
    "grid": {"disturbance.scale": [0.5, 1.0], "controller.rbf.sigma": [1.0, 2.0]},
    "random": {
        "samples": 3,
        "seed": 7,
        "params": {
            "events.mass_drop.fraction": {"uniform": [0.1, 0.4]},
            "controller.rbf.w_max": {"loguniform": [5.0, 50.0]},
            "plant.gyroscopic": {"choice": [True, False]},
            "disturbance.phase": {"uniform_vector": {"size": 6, "range": [0.0, 6.283185307179586]}},
        },
    },
}


# --------------------------------------------------------------------------- expansion


def test_grid_and_random_expansion_is_deterministic() -> None:
    a = sw.expand(sw.parse_sweep(MC))
    b = sw.expand(sw.parse_sweep(MC))
    assert len(a) == 2 * 2 * 3
    assert [r.run_id for r in a] == [r.run_id for r in b]
    assert [r.varied for r in a] == [r.varied for r in b]
    assert len({r.run_id for r in a}) == len(a)
    # grid order: last key fastest, each grid point x every sample
    assert [(r.varied["disturbance.scale"], r.varied["controller.rbf.sigma"], r.sample) for r in a[:4]] == [
        (0.5, 1.0, 0), (0.5, 1.0, 1), (0.5, 1.0, 2), (0.5, 2.0, 0)]
    for r in a:
        v = r.varied
        assert 0.1 <= v["events.mass_drop.fraction"] <= 0.4
        assert 5.0 <= v["controller.rbf.w_max"] <= 50.0
        assert v["plant.gyroscopic"] in (True, False)
        assert len(v["disturbance.phase"]) == 6 and all(0 <= p <= 6.3 for p in v["disturbance.phase"])
        # the config each run gets holds the drawn values
        assert r.config["events"]["mass_drop"]["fraction"] == v["events.mass_drop.fraction"]
        assert r.config["disturbance"]["phase"] == v["disturbance.phase"]
        assert r.config["sim"]["duration"] == 3.0
    # every grid point sees the same random draws
    draws = {}
    for r in a:
        key = r.sample
        d = {k: r.varied[k] for k in MC["random"]["params"]}
        assert draws.setdefault(key, d) == d
    # another seed draws other values; more samples keep the earlier draws
    other = sw.expand(sw.parse_sweep({**MC, "random": {**MC["random"], "seed": 8}}))
    assert other[0].varied["events.mass_drop.fraction"] != a[0].varied["events.mass_drop.fraction"]
    more = sw.expand(sw.parse_sweep({**MC, "grid": {}, "random": {**MC["random"], "samples": 5}}))
    assert [sw.draw(sw.parse_sweep(MC), i) for i in range(3)] == [
        {k: r.varied[k] for k in MC["random"]["params"]} for r in more[:3]]


def test_repeat_over_pairs_identical_random_draws() -> None:
    spec = sw.parse_sweep({
        "set": {"sim.duration": 1.0},
        "random": {"samples": 3, "seed": 1, "params": {"disturbance.scale": {"uniform": [0.5, 2.0]},
                                                       "events.mass_drop.time": {"uniform": [0.2, 0.8]}}},
        "repeat_over": {"controller.name": ["gftsm_rbf", "gftsm"]},
    })
    runs = sw.expand(spec)
    assert len(runs) == 6 and len({r.run_id for r in runs}) == 6
    for i in range(3):
        a, b = (r for r in runs if r.sample == i)
        assert {a.varied["controller.name"], b.varied["controller.name"]} == {"gftsm_rbf", "gftsm"}
        for k in ("disturbance.scale", "events.mass_drop.time"):
            assert a.varied[k] == b.varied[k]
    assert sw.columns(spec)[:5] == ["run_id", "sample", "disturbance.scale", "events.mass_drop.time",
                                    "controller.name"]


def test_cases_run_once_per_grid_point_with_the_same_draws_and_name_their_columns(tmp_path: Path) -> None:
    """cases: named override sets; grid x cases x draws x repeats, every case sees the same
    draws, the case's keys are columns (empty where a case does not set them), and a case's
    name is part of its run id."""
    data = {
        "set": FAST,
        "grid": {"disturbance.scale": [0.5, 1.0]},
        "cases": {"ideal": {}, "lag": {"plant.motor_tau": 0.02},
                  "lag_and_delay": {"plant.motor_tau": 0.02, "sensors.delay_ticks": 2}},
        "random": {"samples": 2, "seed": 3, "params": {"events.mass_drop.fraction": {"uniform": [0.1, 0.4]}}},
        "repeat_over": {"controller.name": ["gftsm_rbf", "pid"]},
    }
    spec = sw.parse_sweep(data)
    runs = sw.expand(spec)
    assert len(runs) == spec.n_combinations == 2 * 3 * 2 * 2
    assert len({r.run_id for r in runs}) == len(runs)
    assert [r.varied["case"] for r in runs[:12]] == ["ideal"] * 4 + ["lag"] * 4 + ["lag_and_delay"] * 4
    assert sw.columns(spec)[:8] == ["run_id", "sample", "disturbance.scale", "case", "plant.motor_tau",
                                    "sensors.delay_ticks", "events.mass_drop.fraction", "controller.name"]
    by = {(r.varied["disturbance.scale"], r.varied["case"], r.sample, r.varied["controller.name"]): r for r in runs}
    for s in (0, 1):
        fr = {by[(0.5, c, s, "pid")].varied["events.mass_drop.fraction"] for c in spec.cases}
        assert len(fr) == 1  # every case flies the same draw
    lag = by[(1.0, "lag_and_delay", 1, "gftsm_rbf")]
    assert lag.config["plant"]["motor_tau"] == 0.02 and lag.config["sensors"]["delay_ticks"] == 2
    assert by[(1.0, "ideal", 1, "gftsm_rbf")].config["plant"]["motor_tau"] == 0.0
    # the name is hashed with the overrides: an empty case is not the plain run
    plain = sw.expand(sw.parse_sweep({k: v for k, v in data.items() if k != "cases"}))
    assert not {r.run_id for r in plain} & {r.run_id for r in runs}
    # the resolved spec keeps the cases; the results file has the case's columns
    path = write_sweep(tmp_path, {"set": {"sim.duration": 0.5, "events.mass_drop.enabled": False},
                                  "cases": {"ideal": {}, "lag": {"plant.motor_tau": 0.02}}})
    out = tmp_path / "out"
    assert sw.run_sweep(path, out).counts["completed"] == 2
    rows = {r["case"]: r for r in sw.read_results(out)}
    assert rows["ideal"]["plant.motor_tau"] is None and rows["lag"]["plant.motor_tau"] == 0.02
    assert sorted(r.run_id for r in sw.expand(sw.load_sweep(out / "sweep.yaml"))) == sorted(
        r["run_id"] for r in rows.values())
    # more cases (with the same keys) is the same study: --resume runs only the new one; a
    # changed case is refused
    path2 = write_sweep(tmp_path, {"set": {"sim.duration": 0.5, "events.mass_drop.enabled": False},
                                   "cases": {"ideal": {}, "lag": {"plant.motor_tau": 0.02},
                                             "lag30": {"plant.motor_tau": 0.03}}}, "more.yaml")
    assert sw.run_sweep(path2, out, resume=True).ran == 1
    path3 = write_sweep(tmp_path, {"set": {"sim.duration": 0.5, "events.mass_drop.enabled": False},
                                   "cases": {"ideal": {}, "lag": {"plant.motor_tau": 0.03}}}, "changed.yaml")
    with pytest.raises(QuadMjError, match="cases"):
        sw.run_sweep(path3, out, resume=True)


def test_run_id_is_a_stable_hash_of_the_overrides() -> None:
    rid = sw.run_id([("a.b", 1.5), ("c", [1, 2])])
    assert rid == sw.run_id([("c", [1, 2]), ("a.b", 1.5)])  # order does not matter
    assert rid != sw.run_id([("a.b", 1.25), ("c", [1, 2])])
    assert len(rid) == 12 and int(rid, 16) >= 0


# --------------------------------------------------------------------------- running


def test_results_csv_has_one_row_per_run_with_the_expected_columns(tmp_path: Path) -> None:
    path = write_sweep(tmp_path, {"set": FAST, "grid": {"disturbance.scale": [0.5, 1.5]},
                                  "repeat_over": {"controller.name": ["gftsm_rbf", "gftsm"]}})
    out = tmp_path / "out"
    seen = []
    res = sw.run_sweep(path, out, progress=lambda d, t: seen.append((d, t)))
    assert res.ran == 4 and res.counts["completed"] == 4
    assert seen == [(1, 4), (2, 4), (3, 4), (4, 4)]
    with open(out / "results.csv", newline="") as f:
        header = next(csv.reader(f))
    assert header == ["run_id", "disturbance.scale", "controller.name", "status", "message",
                      *METRIC_DOCS, "wall_time_s"]
    rows = sw.read_results(out)
    assert len(rows) == 4 and len({r["run_id"] for r in rows}) == 4
    for r in rows:
        assert r["status"] == "completed" and r["message"] == ""
        assert isinstance(r["rmse_z"], float) and r["samples"] == 3000 and r["diverged"] is False
        assert r["wall_time_s"] > 0
    assert {(r["disturbance.scale"], r["controller.name"]) for r in rows} == {
        (0.5, "gftsm_rbf"), (0.5, "gftsm"), (1.5, "gftsm_rbf"), (1.5, "gftsm")}
    # the resolved spec: re-parsing it gives the same runs
    again = sw.expand(sw.load_sweep(out / "sweep.yaml"))
    assert sorted(r.run_id for r in again) == sorted(r["run_id"] for r in rows)
    assert yaml.safe_load((out / "sweep.yaml").read_text())["base"] == "paper"


def test_diverging_and_failing_runs_are_recorded_and_the_others_still_run(tmp_path: Path) -> None:
    boom = tmp_path / "boom_ctrl.py"
    boom.write_text(BOOM)
    path = write_sweep(tmp_path, {
        "set": {"sim.duration": 2.0, "controller.module": str(boom)},
        "grid": {"sim.box_max": [[0.01, 50.0, 50.0], [50.0, 50.0, 50.0]],
                 "controller.name": ["boom", "gftsm_rbf"]},
    })
    res = sw.run_sweep(path, tmp_path / "out")
    assert res.ran == 4 and res.counts == {"completed": 1, "diverged": 1, "error": 2}
    rows = {(tuple(r["sim.box_max"]), r["controller.name"]): r for r in sw.read_results(tmp_path / "out")}
    div = rows[((0.01, 50.0, 50.0), "gftsm_rbf")]
    assert div["status"] == "diverged" and div["message"].startswith("diverged at t=")
    assert "left the box" in div["message"] and div["diverged"] is True and div["samples"] > 0
    for box in ((0.01, 50.0, 50.0), (50.0, 50.0, 50.0)):
        err = rows[(box, "boom")]
        assert err["status"] == "error" and err["message"].endswith("RuntimeError: boom at t > 0.1")
        assert err["rmse_z"] is None
    assert rows[((50.0, 50.0, 50.0), "gftsm_rbf")]["status"] == "completed"


def test_resume_skips_finished_runs_and_retries_errors(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "out"
    data = {"set": FAST, "grid": {"disturbance.scale": [0.5, 1.0]}}
    sw.run_sweep(write_sweep(tmp_path, data), out)
    with pytest.raises(QuadMjError, match="not empty"):
        sw.run_sweep(write_sweep(tmp_path, data), out)

    calls = []
    real = sw.run_one

    def counting(spec: sw.RunSpec) -> dict:
        calls.append(spec.varied["disturbance.scale"])
        return real(spec)

    monkeypatch.setattr(execute_mod, "run_one", counting)  # where execute looks it up
    res = sw.run_sweep(write_sweep(tmp_path, data), out, resume=True)
    assert calls == [] and res.skipped == 2 and res.ran == 0
    # a third grid value: only the new run executes
    bigger = {"set": FAST, "grid": {"disturbance.scale": [0.5, 1.0, 2.0]}}
    res = sw.run_sweep(write_sweep(tmp_path, bigger), out, resume=True)
    assert calls == [2.0] and res.skipped == 2
    # an error row is dropped and run again; a torn last line is dropped too
    text = (out / "results.csv").read_text().splitlines(keepends=True)
    text[1] = text[1].replace(",completed,", ",error,")
    (out / "results.csv").write_text("".join(text) + text[2][:20])
    calls.clear()
    sw.run_sweep(write_sweep(tmp_path, bigger), out, resume=True)
    assert len(calls) == 1
    rows = sw.read_results(out)
    assert len(rows) == 3 and {r["status"] for r in rows} == {"completed"}
    assert sorted(r["disturbance.scale"] for r in rows) == [0.5, 1.0, 2.0]
    # a second sweep cannot write into a folder that a running one holds
    held = sw.plan(sw.load_sweep(write_sweep(tmp_path, bigger)), out, resume=True)
    with pytest.raises(QuadMjError, match="another quad-mj sweep is writing into this folder"):
        sw.plan(sw.load_sweep(write_sweep(tmp_path, bigger)), out, resume=True)
    held.lock.release()
    # another set of varied keys cannot resume into the same folder
    with pytest.raises(QuadMjError, match="other columns"):
        sw.plan(sw.parse_sweep({"set": FAST, "grid": {"sim.seed": [1]}}), out, resume=True)


@pytest.mark.parametrize("shared", [True, False])
def test_save_logs_writes_one_folder_per_run(tmp_path: Path, shared: bool) -> None:
    """Workers write the logs; without a shared filesystem (a remote Ray cluster) the parent does."""
    from quad_mj.analysis.results import load_log

    path = write_sweep(tmp_path, {"set": FAST, "grid": {"disturbance.scale": [0.5, 1.0]}})
    ex = LocalExecutor(1)
    ex.shared_filesystem = shared
    sw.run_sweep(path, tmp_path / "out", save_logs=True, executor=ex, csv=not shared)
    rows = sw.read_results(tmp_path / "out")
    assert len(rows) == 2
    for r in rows:
        d = tmp_path / "out" / "runs" / r["run_id"]
        # log.csv only when asked (asked here where the parent writes the files, not where the workers do)
        assert {p.name for p in d.iterdir()} == {"log.npz", "metrics.json", "config.yaml"} | (
            set() if shared else {"log.csv"})
        assert load_log(d)["meta"]["run_id"] == r["run_id"]
        assert json.loads((d / "metrics.json").read_text())["samples"] == r["samples"]


def test_two_local_workers_give_the_same_rows_as_one(tmp_path: Path) -> None:
    spec = sw.parse_sweep({"set": FAST, "grid": {"disturbance.scale": [0.5, 2.0]},
                           "repeat_over": {"controller.name": ["gftsm_rbf", "gftsm"]}})
    with LocalExecutor(2) as ex:
        sw.execute(sw.plan(spec, tmp_path / "two"), ex)
    sw.run_sweep(spec, tmp_path / "one", executor=LocalExecutor(1))
    one, two = sw.read_results(tmp_path / "one"), sw.read_results(tmp_path / "two")
    assert len(one) == 4
    assert strip_time(one) == strip_time(two)


def test_a_forking_sweep_loads_its_first_group_here_once_and_flies_the_same_rows(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Workers forked from the sweep's process start with what it loaded: the sweep builds its first
    group's runner here (the model of its lanes, its step's machine code) before the pool forks, and
    flies the same rows as one worker flying here (which loads nothing ahead)."""
    from quad_mj.studies import rows

    loaded: list[list[str]] = []
    monkeypatch.setattr(execute_mod, "preload", lambda specs: (loaded.append([s.run_id for s in specs]),
                                                               rows.preload(specs)))
    spec = sw.parse_sweep({"set": FAST, "grid": {"disturbance.scale": [0.5, 2.0]},
                           "repeat_over": {"controller.name": ["gftsm_rbf", "gftsm"]}})
    with LocalExecutor(2) as ex:
        forks = ex.forks_workers()
        sw.execute(sw.plan(spec, tmp_path / "two"), ex, batch=3)
        assert not ex.forks_workers()  # (its pool runs now)
    runs = sw.read_results(tmp_path / "two")
    if forks:  # one group of three, once
        assert len(loaded) == 1 and len(loaded[0]) == 3 and set(loaded[0]) <= {r["run_id"] for r in runs}
    else:  # (a thread of pytest's: a forkserver's workers, which inherit nothing)
        assert loaded == []
    sw.execute(sw.plan(spec, tmp_path / "one"), LocalExecutor(1), batch=3)
    assert len(loaded) == (1 if forks else 0)  # (no pool, nothing forks: nothing loaded ahead)
    assert strip_time(sw.read_results(tmp_path / "one")) == strip_time(runs)


def test_preload_builds_the_runner_and_loads_its_step_but_flies_and_compiles_nothing(
        monkeypatch: pytest.MonkeyPatch) -> None:
    from quad_mj.sim.runner import Runner
    from quad_mj.studies.rows import preload

    specs = sw.expand(sw.parse_sweep({"set": FAST, "repeat_over": {"controller.name": ["gftsm_rbf", "gftsm"]}}))
    loaded: list[Runner] = []
    real = Runner.compile
    monkeypatch.setattr(Runner, "compile", lambda self: (loaded.append(self), real(self))[1])
    monkeypatch.setattr(Runner, "advance", lambda self, n: pytest.fail("preload flew"))
    preload(specs)
    assert len(loaded) == 1 and len(loaded[0].lanes) == 2 and loaded[0].stream is not None
    assert loaded[0]._compiled and not loaded[0].needs_compile
    monkeypatch.setattr(Runner, "needs_compile", property(lambda self: True))  # a step not cached yet
    preload(specs)
    assert len(loaded) == 1  # left to the workers (the compile notice says so)
    bad = sw.RunSpec("bad", 0, None, {}, [], {"sim": {"physics_hz": -1.0}})
    assert preload([bad]) is None  # (its run reports the error)
    assert len(loaded) == 1


def test_local_executor_yields_exceptions_and_results() -> None:
    with LocalExecutor(2, window=2) as ex:
        got = dict(ex.imap_unordered(_invert, [1, 2, 0, 4, 5]))
    assert got[1] == 1.0 and got[4] == 0.25 and isinstance(got[0], ZeroDivisionError)


def _invert(x: int) -> float:
    return 1 / x


def test_ray_missing_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(QuadMjError, match=r"ray is not installed: pip install 'quad-mj\[ray\]'"):
        RayExecutor()


# --------------------------------------------------------------------------- bad sweep files


@pytest.mark.parametrize(("data", "pieces"), [
    ({"grd": {"sim.duration": [1]}}, ["unknown top-level key 'grd'", "did you mean 'grid'"]),
    ({"grid": {"sim.duraton": [1.0]}}, ["grid: sim.duraton: unknown key", "did you mean 'sim.duration'"]),
    ({"set": {"controller.name": "gftsn_rbf"}}, ["set: controller.name: unknown controller", "gftsm_rbf"]),
    ({"random": {"samples": 2, "params": {"disturbance.scale": {"uniform": [-2.0, -1.0]}}}},
     ["random.params: disturbance.scale: must be >= 0"]),
    ({"random": {"samples": 2, "params": {"disturbance.phase": {"uniform_vector": {"size": 5, "range": [0, 1]}}}}},
     ["random.params: disturbance.phase: needs 6 values"]),
    ({"random": {"samples": 2, "params": {"disturbance.scale": {"normal": [0, 1]}}}},
     ["random.params.disturbance.scale: unknown distribution 'normal'"]),
    ({"random": {"samples": 2, "params": {"disturbance.scale": {"uniform": [2.0, 1.0]}}}},
     ["random.params.disturbance.scale: uniform: lo 2 > hi 1"]),
    ({"random": {"samples": 2, "params": {"x.y": {"loguniform": [0.0, 1.0]}}}}, ["loguniform: bounds must be > 0"]),
    ({"random": {"samples": 2, "params": {"x.y": {"uniform_vector": {"range": [0, 1]}}}}},
     ["random.params.x.y: uniform_vector: expected {size: N, range: [lo, hi]}"]),
    ({"random": {"samples": 0, "params": {"x.y": {"uniform": [0, 1]}}}}, ["random.samples: expected an integer >= 1"]),
    ({"random": {"samples": 1, "sed": 3, "params": {"x.y": {"uniform": [0, 1]}}}}, ["did you mean 'random.seed'"]),
    ({"grid": {"sim.duration": []}}, ["grid.sim.duration: expected a non-empty list"]),
    ({"grid": {"sim.duration": [1.0, 1.0]}}, ["grid.sim.duration: duplicate value 1.0"]),
    ({"set": {"sim.duration": 1.0}, "grid": {"sim.duration": [2.0]}}, ["grid.sim.duration: also set in set"]),
    ({"set": {"sim": {"duration": 1.0}}, "grid": {"sim.duration": [2.0]}}, ["grid.sim.duration: overlaps 'sim'"]),
    ({"base": "no_such_config"}, ["base: no such file 'no_such_config'"]),
    ({"cases": []}, ["cases: expected a non-empty mapping of case name"]),
    ({"cases": {"calm": [1]}}, ["cases.calm: expected a mapping of dotted.key: value"]),
    ({"cases": {" calm": {}}}, ["cases: ' calm' is not a case name"]),
    ({"cases": {"calm": {"sim.duraton": 1.0}}}, ["cases.calm: sim.duraton: unknown key",
                                               "did you mean 'sim.duration'"]),
    ({"cases": {"lag": {"plant.motor_tau": -1.0}}}, ["cases.lag: plant.motor_tau: must be"]),
    ({"set": {"plant.motor_tau": 0.01}, "cases": {"lag": {"plant.motor_tau": 0.02}}},
     ["cases.lag.plant.motor_tau: also set in set"]),
    ({"grid": {"wind": [{}]}, "cases": {"w": {"wind.speed": 1.0}}}, ["cases.w.wind.speed: overlaps 'wind' in grid"]),
    ({"cases": {"w": {"wind": {}, "wind.speed": 1.0}}}, ["cases.w.wind.speed: overlaps 'wind' in the same case"]),
])
def test_bad_sweep_files_name_the_file_and_the_key(tmp_path: Path, data: dict, pieces: list[str]) -> None:
    path = write_sweep(tmp_path, data, "bad.yaml")
    with pytest.raises(ConfigError) as ei:
        sw.expand(sw.load_sweep(path))
    msg = str(ei.value)
    assert msg.startswith(str(path)) and "\n" not in msg
    for piece in pieces:
        assert piece in msg


def test_cli_bad_sweep_exits_2_and_writes_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from quad_mj.apps.cli import main

    path = write_sweep(tmp_path, {"set": FAST, "grid": {"sim.duraton": [1.0]}}, "bad.yaml")
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("quad-mj: error: ") and "sim.duraton" in err and len(err.splitlines()) == 1
    assert not out.exists()
    assert main(["sweep", str(path), "--out", str(out), "--address", "auto"]) == 2
    assert main(["sweep-plot", str(out)]) == 2


# --------------------------------------------------------------------------- plots and the summary


@pytest.mark.slow
def test_cli_sweep_with_plots_and_summary(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                         small_figures: None) -> None:
    from quad_mj.apps.cli import main

    path = write_sweep(tmp_path, {
        "set": FAST,
        "grid": {"trajectory.kind": ["helix", "hover"]},
        "random": {"samples": 3, "seed": 3, "params": {"disturbance.scale": {"uniform": [0.5, 2.0]}}},
        "repeat_over": {"controller.name": ["gftsm_rbf", "gftsm"]},
    })
    out = tmp_path / "mc"
    assert main(["sweep", str(path), "--out", str(out), "--plot", "--workers", "1"]) == 0
    text = capsys.readouterr().out
    assert "12 runs" in text and ": 12 tracked, 0 lost, 0 diverged, 0 errors" in text
    names = {p.name for p in (out / "plots").iterdir()}
    assert names == {"metrics_by_controller.png", "vs_trajectory.kind.png", "vs_disturbance.scale.png",
                     "paired.png", "recovery_cdf.png"}
    for p in (out / "plots").iterdir():
        assert p.read_bytes()[:8] == PNG_SIGNATURE
    assert main(["sweep-plot", str(out), "--summary"]) == 0
    table = capsys.readouterr().out
    assert table == (out / "summary.md").read_text()
    lines = table.splitlines()
    assert lines[0] == "| | GFTSM-RBF | GFTSM |"
    assert "| runs | 6 | 6 |" in lines and "| diverged | 0 | 0 |" in lines
    for m in ("rmse_z", "z_recovery_time", "steady_err_z", "chattering_index"):
        assert any(line.startswith(f"| {m} median") for line in lines)
        assert any(line.startswith(f"| {m} p95") for line in lines)
    assert any(line.startswith("| recovered within 2 s |") for line in lines)
    assert "Paired over 6 draws" in table


def test_summary_table_statistics(tmp_path: Path) -> None:
    from quad_mj.studies.plots import summary_table

    cols = ["run_id", "sample", "controller.name", "status", "message", "rmse_z", "z_recovery_time",
            "steady_err_z", "chattering_index"]
    rows = [
        ["a0", "0", "gftsm_rbf", "completed", "", "1.0", "0.5", "0.1", "3"],
        ["a1", "1", "gftsm_rbf", "completed", "", "2.0", "3.0", "0.2", "4"],
        ["a2", "2", "gftsm_rbf", "diverged", "diverged at t=1 s: x", "9.0", "", "", ""],
        ["b0", "0", "gftsm", "completed", "", "4.0", "", "0.3", "5"],
        ["b1", "1", "gftsm", "completed", "", "1.5", "1.0", "0.4", "6"],
    ]
    with open(tmp_path / "results.csv", "w", newline="") as f:
        csv.writer(f).writerows([cols, *rows])
    lines = summary_table(tmp_path / "results.csv").splitlines()
    assert "| diverged | 1 | 0 |" in lines
    assert "| rmse_z median (m) | 1.5 | 2.75 |" in lines  # completed runs only
    assert "| z_recovery_time median (s) | 1.75 | not recovered |" in lines  # never recovered = inf
    assert "| recovered within 2 s | 33.3 % (1/3) | 50.0 % (1/2) |" in lines
    assert lines[-1].startswith("Paired over 2 draws that both completed (GFTSM-RBF vs GFTSM): "
                                "GFTSM-RBF lower rmse_z in 1/2")


def test_batched_execution_gives_the_same_rows_as_one_by_one(tmp_path):
    """--batch G flies compatible runs in one model: every metric is the same as one by one."""
    sweep = tmp_path / "s.yaml"
    sweep.write_text("set: {sim.duration: 1.0}\ngrid: {disturbance.scale: [0.5, 1.0, 2.0]}\n"
                     "repeat_over: {controller.name: [gftsm_rbf, gftsm]}\n")
    from quad_mj.apps.cli import main

    assert main(["sweep", str(sweep), "--out", str(tmp_path / "one"), "--workers", "1", "--quiet"]) == 0
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "bat"), "--workers", "1", "--batch", "4",
                 "--quiet"]) == 0
    one = {r["run_id"]: r for r in sw.read_results(tmp_path / "one")}
    bat = {r["run_id"]: r for r in sw.read_results(tmp_path / "bat")}
    assert one.keys() == bat.keys() and len(one) == 6
    for k, r in one.items():
        b = bat[k]
        assert {c: v for c, v in r.items() if c != "wall_time_s"} == {c: v for c, v in b.items() if c != "wall_time_s"}


def test_repeat_over_takes_every_registered_controller_solo_and_batched(tmp_path):
    """The paper's pair and the standard baselines in one sweep: pid and se3 fly one by one
    (only the cascade is batched), every run completes, and --batch changes no metric."""
    names = ["gftsm_rbf", "gftsm", "pid", "se3"]
    sweep = tmp_path / "s.yaml"
    sweep.write_text("set: {sim.duration: 1.0, events.mass_drop.time: 0.5}\ngrid: {disturbance.scale: [0.5, 2.0]}\n"
                     f"repeat_over: {{controller.name: [{', '.join(names)}]}}\n")
    from quad_mj.apps.cli import main

    assert main(["sweep", str(sweep), "--out", str(tmp_path / "one"), "--workers", "1", "--quiet"]) == 0
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "bat"), "--workers", "1", "--batch", "8",
                 "--quiet"]) == 0
    one = {r["run_id"]: r for r in sw.read_results(tmp_path / "one")}
    bat = {r["run_id"]: r for r in sw.read_results(tmp_path / "bat")}
    assert sorted(r["controller.name"] for r in one.values()) == sorted(names * 2)
    assert all(r["status"] == "completed" for r in one.values())
    assert one.keys() == bat.keys()
    for k, r in one.items():
        assert {c: v for c, v in r.items() if c != "wall_time_s"} == {
            c: v for c, v in bat[k].items() if c != "wall_time_s"}


def test_batch_must_be_positive(tmp_path, capsys):
    sweep = tmp_path / "s.yaml"
    sweep.write_text("set: {sim.duration: 0.1}\n")
    from quad_mj.apps.cli import main

    assert main(["sweep", str(sweep), "--out", str(tmp_path / "x"), "--batch", "0", "--quiet"]) == 2
    assert "--batch: must be >= 1, got 0" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


# --------------------------------------------------------------------------- sizes and bounds refused up front


@pytest.mark.parametrize(("data", "piece"), [
    ({"set": {"sim.duration": 0.1},
      "random": {"samples": 10**9, "params": {"disturbance.scale": {"uniform": [0.5, 2.0]}}}},
     "random.samples (1000000000): 1,000,000,000 runs, more than the 100,000 a sweep may have"),
    ({"grid": {k: list(range(1000)) for k in ("sim.duration", "disturbance.scale", "sim.seed", "plant.motor_tau")}},
     "grid (1000 x 1000 x 1000 x 1000): 1,000,000,000,000 runs"),
    ({"grid": {"disturbance.scale": list(range(10))}, "cases": {"a": {}, "b": {}},
      "random": {"samples": 2501, "params": {"sim.seed": {"integers": [0, 9]}}},
      "repeat_over": {"controller.name": ["gftsm_rbf", "gftsm"]}},
     "grid (10) x cases (2) x random.samples (2501) x repeat_over (2): 100,040 runs"),
])
def test_a_sweep_of_too_many_runs_is_refused_before_expanding(tmp_path: Path, data: dict, piece: str) -> None:
    """Counted from the section sizes: no list of runs, grid points or samples is built first."""
    path = write_sweep(tmp_path, data, "big.yaml")
    with pytest.raises(ConfigError) as ei:
        sw.load_sweep(path)
    msg = str(ei.value)
    assert msg.startswith(f"{path}: ") and "\n" not in msg and piece in msg, msg


def test_the_run_limit_is_checked_again_by_expand(monkeypatch: pytest.MonkeyPatch) -> None:
    """A spec parsed within the limit and then changed in Python is refused by expand, before it builds runs."""
    spec = sw.parse_sweep({"set": {"sim.duration": 0.1}, "grid": {"disturbance.scale": [0.5, 1.0, 1.5]}})
    assert sw.parse_sweep({"random": {"samples": sw.MAX_RUNS, "params": {"x.y": {"uniform": [0, 1]}}}}).samples
    monkeypatch.setattr(spec_mod, "MAX_RUNS", 2)
    with pytest.raises(ConfigError, match=r"^<sweep>: grid \(3\): 3 runs, more than the 2 a sweep may have"):
        sw.expand(spec)


@pytest.mark.parametrize(("dist", "piece"), [
    ({"uniform": [-1e308, 1e308]}, "random.params.disturbance.scale: uniform: hi - lo must be finite"),
    ({"uniform": [0, 10**400]}, "uniform: expected [lo, hi] (two finite numbers), got [0, 1000"),
    ({"loguniform": [1e-300, 10**400]}, "loguniform: expected [lo, hi] (two finite numbers)"),
    ({"integers": [0, 10**23]}, "integers: bounds must be within int64 [-2**63, 2**63 - 1], got [0, 1"),
    ({"integers": [-(2**63) - 1, 0]}, "integers: bounds must be within int64"),
    ({"uniform_vector": {"size": 10**12, "range": [0, 1]}}, "uniform_vector: size must be an integer in 1..10000"),
    ({"uniform_vector": {"size": 6, "range": [-1e308, 1e308]}}, "uniform_vector range: hi - lo must be finite"),
])
def test_distributions_numpy_cannot_draw_are_refused_naming_the_key(tmp_path: Path, dist: dict, piece: str) -> None:
    path = write_sweep(tmp_path, {"random": {"samples": 2, "params": {"disturbance.scale": dist}}}, "bad.yaml")
    with pytest.raises(ConfigError) as ei:
        sw.expand(sw.load_sweep(path))
    msg = str(ei.value)
    assert msg.startswith(f"{path}: ") and "\n" not in msg and len(msg) < 300 and piece in msg, msg


def test_integer_draws_are_exact_over_the_whole_int64_range() -> None:
    """integers bounds are kept as ints (a float rounds 2**60 + 1 and makes 2**63 - 1 out of bounds)."""
    big = 2**60 + 1
    spec = sw.parse_sweep({"random": {"samples": 20, "params": {
        "a.b": {"integers": [2**63 - 2, 2**63 - 1]}, "a.c": {"integers": [big, big]},
        "a.d": {"integers": [-(2**63), 2**63 - 1]}}}})
    for i in range(20):
        d = sw.draw(spec, i)
        assert d["a.b"] in (2**63 - 2, 2**63 - 1) and d["a.c"] == big and -(2**63) <= d["a.d"] < 2**63
    assert spec.to_data()["random"]["params"]["a.c"] == {"integers": [big, big]}
    small = sw.parse_sweep({"random": {"samples": 3, "params": {"a.b": {"integers": [0, 1000]}}}})
    assert [sw.draw(small, i)["a.b"] for i in range(3)] == [
        int(np.random.default_rng(np.random.SeedSequence([0, i, zlib.crc32(b"a.b")])).integers(0, 1000, endpoint=True))
        for i in range(3)]  # the draws of sweeps within 2**53 do not change


@pytest.mark.parametrize("workers", [0, 4097, 10**20])
def test_workers_out_of_range_are_refused_by_every_entry_point(tmp_path: Path, workers: int) -> None:
    import quad_mj
    from quad_mj.studies.executors import make_executor

    msg = f"must be an integer in 1..4096, got {workers}"
    for make, name in ((lambda: LocalExecutor(workers), "--workers"),
                       (lambda: make_executor("local", workers=workers), "--workers"),
                       (lambda: quad_mj.sweep({"set": {"sim.duration": 0.1}}, out=tmp_path / "o", workers=workers),
                        "workers")):  # (the API names its argument)
        with pytest.raises(QuadMjError) as ei:
            make()
        assert str(ei.value) == f"{name}: {msg}"
    assert not (tmp_path / "o").exists()
    assert LocalExecutor(4096).workers == 4096  # (no process is started before the first call)


# --------------------------------------------------------------------------- sweep-plot refusals

PLOT_COLS = ["run_id", "controller.name", "status", "message", "rmse_z", "z_recovery_time", "steady_err_z",
             "chattering_index", "wall_time_s"]


def _plot_folder(folder: Path, rows: int = 3) -> Path:
    folder.mkdir()
    with open(folder / "results.csv", "w", newline="") as f:
        csv.writer(f, lineterminator="\n").writerows(
            [PLOT_COLS, *([f"r{i}", "gftsm", "completed", "", "0.1", "0.5", "0.01", "2", "1"] for i in range(rows))])
    return folder


def _plot_cli(capsys: pytest.CaptureFixture[str], folder: Path, summary: bool) -> str:
    from quad_mj.apps.cli import main

    rc = main(["sweep-plot", str(folder), *(["--summary"] if summary else [])])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and err.startswith("quad-mj: error: "), (rc, err)
    return err


@pytest.mark.parametrize("summary", [False, True], ids=["plots", "summary"])
def test_sweep_plot_refusals_are_one_line_and_write_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                            summary: bool) -> None:
    # not a results file: no status column
    d = tmp_path / "nostatus"
    d.mkdir()
    (d / "results.csv").write_text("a,b\n1,2\n")
    assert "nostatus/results.csv: not a sweep results file (no 'run_id' or 'status' column)" in _plot_cli(
        capsys, d, summary)
    d2 = _plot_folder(tmp_path / "norunid")
    (d2 / "results.csv").write_text("sample,status\n0,completed\n")
    assert "(no 'run_id' column)" in _plot_cli(capsys, d2, summary)
    # a header without rows: both modes say so, neither writes summary.md
    d3 = _plot_folder(tmp_path / "empty", rows=0)
    assert "empty/results.csv: no runs recorded yet" in _plot_cli(capsys, d3, summary)
    # summary.md is a folder
    d4 = _plot_folder(tmp_path / "summarydir")
    (d4 / "summary.md").mkdir()
    assert "summarydir/summary.md: exists and is not a file" in _plot_cli(capsys, d4, summary)
    assert not list((d4 / "summary.md").iterdir())
    for folder in (d, d2, d3, d4):
        assert sorted(p.name for p in folder.iterdir()) == sorted(
            ["results.csv", *(["summary.md"] if folder is d4 else [])]), folder


def test_sweep_plot_into_a_plots_file_is_one_line_and_writes_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                                     small_figures: None) -> None:
    from quad_mj.apps.cli import main

    d = _plot_folder(tmp_path / "mc")
    (d / "plots").write_text("not a folder\n")
    assert "mc/plots: exists and is not a folder" in _plot_cli(capsys, d, summary=False)
    assert (d / "plots").read_text() == "not a folder\n" and not (d / "summary.md").exists()
    (d / "plots").unlink()
    assert main(["sweep-plot", str(d)]) == 0  # the same folder plots once the path is free
    assert (d / "summary.md").is_file() and (d / "plots" / "metrics_by_controller.png").is_file()


def test_a_small_sweep_flying_here_announces_a_first_compile_once(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                                  capsys: pytest.CaptureFixture[str]) -> None:
    """In this process each run announces its own compile; the sweep adds no second line for workers."""
    from quad_mj.apps.cli import main
    from quad_mj.jit import JIT
    from quad_mj.sim import stepgen

    monkeypatch.setattr(stepgen, "_index", lambda name: tmp_path / f"{name}.compiled")  # an empty index
    spec = tmp_path / "two.yaml"
    spec.write_text("base: paper\nset:\n  sim.duration: 0.05\nrepeat_over:\n  controller.name: [gftsm_rbf, gftsm]\n")
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if "compiling the closed loop" in ln]
    assert len(lines) == (1 if JIT else 0), err
    assert "in the workers" not in err


_SMALL = """
import os, sys
from multiprocessing import forkserver
from quad_mj.apps.cli import main
code = main(["sweep", sys.argv[1], "--out", sys.argv[2], "--quiet"] + sys.argv[3:])
children = os.times().children_user + os.times().children_system > 0  # (forked workers, ended and reaped)
print(code, forkserver._forkserver._forkserver_pid is not None or children)
"""


@pytest.mark.parametrize(("extra", "started"), [([], False), (["--workers", "2"], True)])
def test_a_small_sweep_flying_here_starts_no_worker_process(tmp_path: Path, extra: list[str], started: bool) -> None:
    """Without --workers a small sweep flies in this process: no worker process (a forkserver: 0.8 s of
    a two-run sweep)."""
    import subprocess

    spec = tmp_path / "two.yaml"
    spec.write_text("base: paper\nset:\n  sim.duration: 0.05\ngrid:\n  disturbance.scale: [0.5, 1.0]\n")
    r = subprocess.run([sys.executable, "-c", _SMALL, str(spec), str(tmp_path / "out"), *extra], capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.split()[-2:] == ["0", str(started)]


def test_each_run_carries_the_config_the_expansion_checked_equal_to_its_data_loaded_again(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A run's Config travels with it (neither the parent's grouping nor a worker loads it again):
    equal to load_config of its config dict, relative paths made absolute in both, and picklable."""
    import pickle

    from quad_mj.config import load_config

    root = Path(__file__).resolve().parents[2]
    monkeypatch.chdir(root)
    spec = tmp_path / "rel.yaml"
    spec.write_text("base: paper\nset: {model.path: models/paper_quad/scene.xml, sim.duration: 1.0}\n"
                    "grid: {disturbance.scale: [0.5, 1.0]}\n", encoding="utf-8")
    runs = sw.expand(sw.load_sweep(spec))
    for r in runs:
        assert r.cfg is not None and r.load() is r.cfg
        assert Path(r.cfg.model.path).is_absolute() and r.cfg.model.path == r.config["model"]["path"]
        assert load_config(data=r.config) == r.cfg
        assert pickle.loads(pickle.dumps(r)).load() == r.cfg
    bare = spec_mod.RunSpec(runs[0].run_id, 0, None, {}, [], runs[0].config)
    assert bare.load() == runs[0].cfg  # a spec built by hand loads its dict


def test_every_run_is_its_base_with_its_overrides_and_carries_no_copy_of_it_as_data() -> None:
    """The expansion builds each run's Config from the checked base once (config.with_overrides): the
    Config load_config builds from the base and the run's overrides; its data is made when first read."""
    import pickle

    from quad_mj.config import load_config
    from quad_mj.paths import absolute_config
    from quad_mj.studies.expand import _base_data

    spec = sw.load_sweep(Path(__file__).resolve().parents[2] / "configs" / "sweeps" / "monte_carlo.yaml")
    runs = sw.expand(spec)
    base = _base_data(spec)
    assert len(runs) == 200
    for r in runs:
        assert r.config_data is None  # (nothing read it yet: the workers fly r.cfg)
        assert r.cfg == absolute_config(load_config(data=base, overrides=r.overrides))
    sent = pickle.loads(pickle.dumps(runs[1]))
    assert sent.config_data is None and sent.config == runs[1].cfg.to_dict() == runs[1].config


def test_an_override_a_later_run_gets_wrong_names_the_file_and_its_section(tmp_path: Path) -> None:
    path = write_sweep(tmp_path, {"set": FAST, "grid": {"disturbance.scale": [1.0, 2.0, -1.0]}})
    with pytest.raises(ConfigError, match=r"sweep\.yaml: grid: disturbance\.scale") as e:
        sw.expand(sw.load_sweep(path))
    assert len(str(e.value).splitlines()) == 1


def test_a_full_out_folder_is_refused_before_the_sweep_expands(tmp_path: Path,
                                                               monkeypatch: pytest.MonkeyPatch) -> None:
    """A 100,000-run sweep takes a minute to expand: a folder it cannot write into is refused first."""
    from quad_mj.studies import folder

    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine\n")

    def expand(spec):  # noqa: ANN001, ANN202
        raise AssertionError("expanded before the folder was checked")

    monkeypatch.setattr(folder, "expand", expand)
    with pytest.raises(QuadMjError, match=r"folder exists and is not empty \(use --resume"):
        sw.plan(sw.load_sweep(write_sweep(tmp_path, {"set": FAST, "grid": {"disturbance.scale": [1.0]}})), out)
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


@pytest.mark.parametrize("samples, quiet, said", [(2000, False, True), (2000, True, False), (1999, False, False)])
def test_a_large_sweep_says_it_builds_its_configs_before_it_does(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                                 samples: int, quiet: bool, said: bool) -> None:
    from quad_mj.apps.cli import main

    path = write_sweep(tmp_path, {"set": FAST, "random": {"samples": samples, "seed": 1,
                                                          "params": {"disturbance.scale": {"uniform": [0.5, 2.0]}}}})
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine\n")  # (refused before the expansion: the test builds no config)
    assert main(["sweep", str(path), "--out", str(out), *(["--quiet"] if quiet else [])]) == 2
    err = capsys.readouterr().err.splitlines()
    note = f"quad-mj: building and checking the configs of {samples:,} runs first"
    assert err[:1] == ([note] if said else [err[0]]) and len(err) == (2 if said else 1)
    assert "folder exists and is not empty" in err[-1]


def test_the_sweep_command_sets_up_without_the_collector_and_flies_with_the_set_up_frozen(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """`quad-mj sweep` builds its configs with Python's collector off (long-lived objects it would walk
    for nothing), freezes them before the runs fly (forked workers inherit them frozen), and leaves the
    collector as it found it: on, nothing frozen (the command may run inside a longer process)."""
    import gc

    from quad_mj.apps.cli import main

    seen: dict[str, tuple[bool, int]] = {}
    real_plan, real_execute = sw.plan, sw.execute
    monkeypatch.setattr(sw, "plan", lambda *a, **k: (seen.setdefault("plan", (gc.isenabled(), gc.get_freeze_count())),
                                                     real_plan(*a, **k))[1])
    monkeypatch.setattr(sw, "execute", lambda *a, **k: (seen.setdefault("fly", (gc.isenabled(), gc.get_freeze_count())),
                                                        real_execute(*a, **k))[1])
    sweep = write_sweep(tmp_path, {"set": {"sim.duration": 0.2}, "grid": {"disturbance.scale": [0.5, 1.0]}})
    assert gc.isenabled() and gc.get_freeze_count() == 0
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    assert seen["plan"] == (False, 0) and seen["fly"][0] and seen["fly"][1] > 1000
    assert gc.isenabled() and gc.get_freeze_count() == 0
    assert main(["sweep", str(tmp_path / "missing.yaml"), "--out", str(tmp_path / "o2")]) == 2  # (refused)
    assert gc.isenabled() and gc.get_freeze_count() == 0
