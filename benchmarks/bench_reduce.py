"""What a sweep's metrics cost: the compiled fold of :mod:`quad_mj.sim.reduce` against numpy's reducer.

One group of 8 Monte Carlo lanes (``configs/sweeps/monte_carlo.yaml``, the first 8 runs) is flown
once as a sweep flies it (5000-step stretches); each lane's drained stretches are kept. Then, in
one process, in turns, ``--rounds`` times (CPU seconds, medians; the machine's speed drifts, so the
two are timed back to back on the same rows):

* ``numpy``: ``MetricsReducer.feed_rows`` of each stretch (the sweeps' reduction before the fold),
  then ``result``;
* ``fold``: ``metrics_rows`` of each stretch into a lane's metrics block (what the compiled step
  calls at a stretch's end), then ``block_sums``, ``MetricsReducer.from_sums`` and ``result``.

It prints each one's cost per lane and per row, the stretches' part alone, their ratio, the
bare flight's CPU per lane for scale (the group flown with the blocks off, ``--flights`` times),
and the largest relative difference between the two reductions' metrics.

    python benchmarks/bench_reduce.py [--rounds 21] [--flights 5]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from quad_mj.analysis.metrics import MetricsReducer
from quad_mj.sim import reduce
from quad_mj.sim.batch import BatchSimulation
from quad_mj.sim.kernels import LN
from quad_mj.studies.sweeps import expand, load_sweep

ROOT = Path(__file__).resolve().parent.parent
STREAM = 5000


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=21)
    ap.add_argument("--flights", type=int, default=5)
    args = ap.parse_args()
    cfgs = [r.load() for r in list(expand(load_sweep(ROOT / "configs" / "sweeps" / "monte_carlo.yaml")))[:8]]
    sim = BatchSimulation(cfgs, stream=STREAM)
    stretches: list[list[np.ndarray]] = [[] for _ in sim.lanes]
    while not sim.done:
        sim.advance(STREAM)
        for keep, rows in zip(stretches, sim.drain()):
            keep.append(rows.copy())
    for lane in sim.lanes:
        if lane.status == "running":
            lane.status = "completed"
    reference = sim.run_metrics  # (the same lanes flown by run_metrics: the fold in the step)
    sim.reset()
    in_step = reference()
    lanes = sim.lanes
    nu, cap = sim.airframe.nu, sim.n_samples
    rng = np.stack([sim.airframe.lo, sim.airframe.hi], axis=1)
    n_rows = sum(len(r) for r in stretches[0])
    ncol = stretches[0][0].shape[1]
    W = np.zeros(STREAM * ncol + reduce.metrics_size(nu, cap))
    mo = STREAM * ncol

    def kwargs(lane: object) -> dict:
        c = lane.cfg  # type: ignore[attr-defined]
        return {"mass_drop_time": c.events.mass_drop.drop_time, "ctrl_range": rng, "verdict": c.verdict}

    def numpy_way(with_result: bool = True) -> list[dict]:
        out = []
        for lane, rows_list in zip(lanes, stretches):
            red = MetricsReducer(**kwargs(lane))
            for rows in rows_list:
                red.feed_rows(rows, lane.cols)
            out.append(red.result(lane.status) if with_result else {})
        return out

    def fold_way(with_result: bool = True) -> list[dict]:
        out = []
        for lane, rows_list in zip(lanes, stretches):
            reduce.init_metrics(W, mo, nu, cap, lane.cfg.events.mass_drop.drop_time, sim.airframe.lo, sim.airframe.hi)
            for rows in rows_list:
                W[: rows.size] = rows.ravel()  # (as the step wrote them into the lane's buffer)
                reduce.metrics_rows(W, mo, 0, ncol, 0, len(rows), nu)
            if with_result:
                red = MetricsReducer.from_sums(reduce.block_sums(W, mo, nu), lane.cfg.verdict)
                out.append(red.result(lane.status))
        return out

    def copies_only(with_result: bool = True) -> list[dict]:  # (fold_way's copies into the buffer, for subtracting)
        for rows_list in stretches:
            for rows in rows_list:
                W[: rows.size] = rows.ravel()
        return []

    ways = {"numpy": numpy_way, "fold": fold_way, "copies": copies_only}
    got = {k: f() for k, f in ways.items()}
    t: dict[str, list[float]] = {f"{k}{s}": [] for k in ways for s in ("", " rows")}
    for _ in range(args.rounds):
        for k, f in ways.items():
            for suffix, res in (("", True), (" rows", False)):
                t0 = time.process_time()
                f(res)
                t[k + suffix].append(time.process_time() - t0)
    flights = []
    bare = BatchSimulation(cfgs, stream=STREAM)
    bare.lanes_table[:, LN.metrics] = -1  # (the step then folds nothing)
    for _ in range(args.flights):
        bare.reset()
        t0 = time.process_time()
        while not bare.done:
            bare.advance(STREAM)
            bare.drain()
        flights.append(time.process_time() - t0)
    G = len(lanes)
    med = {k: statistics.median(v) for k, v in t.items()}
    copies = med["copies rows"]
    per_lane = {"numpy": med["numpy"] / G, "fold": (med["fold"] - copies) / G,
                "numpy rows": med["numpy rows"] / G, "fold rows": (med["fold rows"] - copies) / G}
    flight = statistics.median(flights) / G
    print(f"one group of {G} Monte Carlo lanes, 20 s flights ({n_rows} rows each), {STREAM}-step stretches; "
          f"CPU per lane, median of {args.rounds} rounds in turns:")
    for k in ("numpy", "fold"):
        print(f"  {k:5s} {1e3 * per_lane[k]:6.2f} ms  (the stretches alone {1e3 * per_lane[k + ' rows']:.2f} ms, "
              f"{1e9 * per_lane[k + ' rows'] / n_rows:.0f} ns a row; then its metrics)")
    print(f"  fold / numpy: {per_lane['fold'] / per_lane['numpy']:.2f} in all, the stretches alone "
          f"{per_lane['fold rows'] / per_lane['numpy rows']:.2f}; the bare flight {1e3 * flight:.1f} ms a lane "
          f"(the fold {100 * per_lane['fold rows'] / flight:.1f} % of it, numpy's passes "
          f"{100 * per_lane['numpy rows'] / flight:.1f} %)")
    worst, differ = 0.0, 0
    for a, b, c in zip(got["numpy"], got["fold"], in_step):
        assert repr(b) == repr(c), "the fold here and the step's fold differ"
        for key, x in a.items():
            y = b[key]
            if isinstance(x, float) and isinstance(y, float) and x != y:
                differ += 1
                worst = max(worst, abs(x - y) / abs(x))
            elif not isinstance(x, float) and x != y:
                raise SystemExit(f"the reductions differ in {key}: {x!r} against {y!r}")
    print(f"  metrics that differ between the two: {differ} of {sum(map(len, got['fold']))}, largest relative "
          f"difference {worst:.2g} (the fold here equals the step's, run_metrics, bit for bit)")


if __name__ == "__main__":
    main()
