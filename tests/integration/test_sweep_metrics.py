"""Sweeps reduce each run as it flies (a streaming runner and :class:`quad_mj.analysis.metrics.MetricsReducer`):
the rows are main's, the metrics are the whole log's but for a sum's last bits.

``tests/data/sweep_metrics_expected.csv`` is the results.csv of ``tests/data/sweep_metrics.yaml``
written by the code before the streaming reducer (every metric computed from the whole 1 kHz log),
so the comparison is against today's values, not against the new code itself.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from quad_mj.analysis.metrics import METRIC_DOCS, MetricsReducer, compute_metrics
from quad_mj.config import load_config
from quad_mj.errors import ConfigError, QuadMjError
from quad_mj.sim.batch import BatchSimulation
from quad_mj.sim.logbuf import rows_dict
from quad_mj.studies import sweeps as sw
from quad_mj.studies.executors import LocalExecutor

DATA = Path(__file__).resolve().parents[1] / "data"
#: largest relative difference allowed between a streamed metric and the whole log's: the sums of
#: squares and of variations are added stretch by stretch (measured: 5.1e-16 over the 200-run Monte
#: Carlo, 3.4e-16 here; docs/speed.md)
REL = 1e-14
#: the versions tests/data/sweep_metrics_expected.csv was written with (main at 832871b). Another MuJoCo
#: steps other physics (ci/min-versions.sh, MuJoCo 3.3.4: rmse_x 7e-8 and chattering_index 1 % apart after
#: 3 s), so the stored metrics are compared only under these versions; the streamed-vs-whole-log
#: comparison (both flown by this run) holds to REL under any
RECORDED_WITH = {"mujoco": "4.2.0", "numpy": "2.4.6", "numba": "0.68.1"}


def _recorded_versions() -> bool:
    import importlib

    return all(importlib.import_module(m).__version__ == v for m, v in RECORDED_WITH.items())


def _rows(path: Path) -> dict[str, dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as f:
        return {r["run_id"]: r for r in csv.DictReader(f)}


def _close(a: str, b: str) -> bool:
    if a == b:
        return True
    try:
        x, y = float(a), float(b)
    except ValueError:
        return False
    return math.isfinite(x) and abs(x - y) <= REL * max(abs(x), abs(y))


VERDICT_COLUMNS = ("verdict", "lost_at", "verdict_text")


@pytest.mark.parametrize("batch", [1, 4])
def test_the_streamed_sweep_writes_the_stored_results_of_the_whole_log_metrics(tmp_path: Path, batch: int) -> None:
    """Every row of the stored results.csv: the same run ids, varied values, statuses and messages
    (4 of the 8 runs diverge after the first stretch), every metric within REL."""
    plan = sw.plan(sw.load_sweep(DATA / "sweep_metrics.yaml"), tmp_path / "out")
    sw.execute(plan, LocalExecutor(workers=1), batch=batch)
    want, got = _rows(DATA / "sweep_metrics_expected.csv"), _rows(tmp_path / "out" / "results.csv")
    assert list(got) and got.keys() == want.keys()
    assert {r["status"] for r in got.values()} == {"completed", "diverged"}
    # the stored file predates the verdict columns: those must equal the whole-log path's (--save-logs)
    whole = sw.plan(sw.load_sweep(DATA / "sweep_metrics.yaml"), tmp_path / "whole")
    sw.execute(whole, LocalExecutor(workers=1), batch=batch, save_logs=True)
    judged = _rows(tmp_path / "whole" / "results.csv")
    same = _recorded_versions()
    for rid, w in want.items():
        g = got[rid]
        assert [k for k in g if k not in VERDICT_COLUMNS] == list(w)
        assert [g[k] for k in VERDICT_COLUMNS] == [judged[rid][k] for k in VERDICT_COLUMNS], rid
        assert judged[rid]["message"] == g["message"]
        for k in w:
            if k == "message" and g["verdict"] == "lost":
                continue  # a lost run's message is its verdict (compared above)
            if k == "wall_time_s":
                continue
            if k in METRIC_DOCS:
                assert not same or _close(w[k], g[k]), (rid, k, w[k], g[k])
                assert _close(judged[rid][k], g[k]), (rid, k, judged[rid][k], g[k])  # streamed = whole log, REL
            elif k == "message":  # the stored file predates the default box's removal (verdict.diverge_error)
                assert g[k] == w[k].replace("[-50, ", "[-inf, "), (rid, k)
            else:
                assert g[k] == w[k], (rid, k)


def _cfgs() -> list:
    over = ["sim.duration=3", "events.mass_drop.time=1.3"]
    return [load_config(overrides=over), load_config(overrides=[*over, "controller.name=gftsm",
                                                                 "sim.box_max=[50,50,0.3]"])]


def test_a_streaming_runner_drains_exactly_the_rows_of_the_whole_log_and_keeps_none() -> None:
    """stream=N: the log buffer holds N steps' rows, drain() after each advance gives them; joined they
    are the whole log bit for bit (also for a lane that diverges mid-run), and no whole log is kept."""
    cfgs = _cfgs()
    whole = BatchSimulation(cfgs).run()
    sim = BatchSimulation(cfgs, stream=700)
    assert all(lane.buf.shape[0] == 700 for lane in sim.lanes)
    parts: list[list[np.ndarray]] = [[], []]
    while not sim.done:
        sim.advance(10_000)  # (capped at the stream's 700 steps)
        for p, rows in zip(parts, sim.drain()):
            p.append(rows.copy())
    for lane, p, lg in zip(sim.lanes, parts, whole):
        rows = np.concatenate(p)
        assert np.array_equal(rows[:, 0], lg["t"])
        assert np.array_equal(rows[:, lane.cols["pos"]], lg["pos"])
        assert np.array_equal(rows[:, lane.cols["thrust"]], lg["thrust"])
    assert sim.lanes[1].status.startswith("diverged") and sim.lanes[1].status == whole[1]["status"]
    with pytest.raises(QuadMjError, match="keeps no log"):
        sim.lanes[0].log()


def test_run_metrics_are_compute_metrics_of_the_whole_logs_but_for_last_bits() -> None:
    cfgs = _cfgs()
    logs = BatchSimulation(cfgs).run()
    sim = BatchSimulation(cfgs, stream=900)
    streamed = sim.run_metrics()
    for c, lg, m, lane in zip(cfgs, logs, streamed, sim.lanes):
        want = compute_metrics(lg, c)
        assert lane.status == lg["status"]
        assert m.keys() == want.keys()
        for k, v in want.items():
            if isinstance(v, float):
                assert m[k] is not None and abs(m[k] - v) <= REL * abs(v), k
            else:
                assert m[k] == v, k


@pytest.mark.parametrize("chunk", [1, 7, 1000])
def test_the_reducer_in_any_chunks_gives_the_metrics_of_one(chunk: int) -> None:
    """Chunks of 1, 7, 1000 rows: every metric that one chunk defines, within REL (None where it is None)."""
    cfg = load_config(overrides=["sim.duration=3", "events.mass_drop.time=1.3", "sim.log_every=3"])
    sim = BatchSimulation([cfg])
    log = sim.run()[0]
    lane = sim.lanes[0]
    rows = lane.buf[: lane.n_logged]
    r = MetricsReducer(mass_drop_time=1.3, ctrl_range=log["ctrl_range"])
    for i in range(0, len(rows), chunk):
        r.feed(rows_dict(rows[i : i + chunk], lane.cols))
    got, want = r.result(log["status"]), compute_metrics(log, cfg)
    assert got.keys() == want.keys()
    for k, v in want.items():
        if isinstance(v, float):
            assert got[k] is not None and abs(got[k] - v) <= REL * abs(v), (k, got[k], v)
        else:
            assert got[k] == v, k


def test_a_streaming_runner_refuses_a_bad_stretch_and_an_undrained_advance() -> None:
    cfg = _cfgs()[0]
    with pytest.raises(ConfigError, match="stream must be an integer >= 1"):
        BatchSimulation([cfg], stream=0)
    sim = BatchSimulation([cfg], stream=100)
    sim.advance(100)
    with pytest.raises(QuadMjError, match="drained after every advance"):
        sim.advance(100)
    with pytest.raises(QuadMjError, match="stream="):
        BatchSimulation([cfg]).drain()


@pytest.mark.parametrize("chunk", [1, 7, 1000, 10_000])
def test_feeding_the_runner_rows_gives_the_metrics_of_feeding_the_log_fields_bit_for_bit(chunk: int) -> None:
    """feed_rows (the runner's rows transposed in one copy) and feed (a dict of the log's fields):
    the same numbers to the last bit, a lane that diverges mid-run included, and the verdict of
    judge_log of the whole log."""
    from quad_mj.analysis.verdict import judge_log

    cfgs = _cfgs()
    sim = BatchSimulation(cfgs)
    logs = sim.run()
    for lane, log, cfg in zip(sim.lanes, logs, cfgs):
        rows = lane.buf[: lane.n_logged]
        a = MetricsReducer(mass_drop_time=1.3, ctrl_range=log["ctrl_range"], verdict=cfg.verdict)
        b = MetricsReducer(mass_drop_time=1.3, ctrl_range=log["ctrl_range"], verdict=cfg.verdict)
        for i in range(0, len(rows), chunk):
            a.feed(rows_dict(rows[i : i + chunk], lane.cols))
            b.feed_rows(rows[i : i + chunk], lane.cols)
        got, want = b.result(log["status"]), a.result(log["status"])
        assert repr(got) == repr(want)
        v = judge_log(log, cfg.verdict)
        assert (got["verdict"], got["lost_at"], got["verdict_text"]) == (v.level, v.since, v.text)
    assert {lg["status"].split(" ")[0] for lg in logs} == {"completed", "diverged"}
