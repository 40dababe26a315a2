"""Drone-steps per second: one-by-one vs batched, measured side by side in one process.

One-by-one: every config is its own Simulation (one MjData each). Batched: groups of G
vehicles per MjModel (quad_mj.batch), one compiled call per step for the whole group.
Both on ``--workers`` processes (default: every core), the paper's controller
(GFTSM-RBF) and scenario with randomized disturbance scale and mass-drop time, so no
two runs are alike. Target (issue): >= 500,000 drone-steps/s on this 2-core machine.

    python benchmarks/bench_throughput.py [--runs 64] [--duration 5] [--groups 8,16,32,64]
"""

from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from quad_mj.batch import BatchSimulation, run_batched
from quad_mj.config import Config, load_config
from quad_mj.simulation import Simulation


def configs(n: int, duration: float) -> list[Config]:
    rng = np.random.default_rng(0)
    out = []
    for _ in range(n):
        scale, drop = rng.uniform(0.5, 2), rng.uniform(0.2 * duration, duration)
        out.append(load_config(overrides=[f"sim.duration={duration}", f"disturbance.scale={scale:.4f}",
                                          f"events.mass_drop.time={drop:.3f}"]))
    return out


def _one(cfg: Config) -> int:
    sim = Simulation(cfg)
    sim.run()
    return sim.n_steps


def _steps(cfg: Config, log: dict) -> int:  # what travels back from a batched worker (as for _one)
    return len(log["t"])


def _warm(_: int) -> None:  # compile (or load from the cache) in each worker before timing
    c = configs(2, 0.01)
    Simulation(c[0]).run()
    BatchSimulation(c).run()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=64)
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--groups", default="4,8,16,32")
    ap.add_argument("--workers", type=int, default=os.cpu_count())
    args = ap.parse_args()
    cfgs = configs(args.runs, args.duration)
    steps = sum(int(round(c.sim.duration * c.sim.physics_hz)) for c in cfgs)
    w = args.workers
    print(f"{args.runs} runs x {args.duration:g} s at 1 kHz = {steps:,} drone-steps, {w} worker processes")
    with ProcessPoolExecutor(max_workers=w) as pool:
        list(pool.map(_warm, range(w)))
        t = time.perf_counter()
        list(pool.map(_one, cfgs, chunksize=max(1, len(cfgs) // (4 * w))))
        base = steps / (time.perf_counter() - t)
        print(f"{'one by one':<16} {base:>12,.0f} drone-steps/s   1.00x")
        for g in (int(x) for x in args.groups.split(",")):
            list(run_batched(cfgs[: g * w], group_size=g, pool=pool, reduce=_steps))  # group model, once per worker
            t = time.perf_counter()
            for _ in run_batched(cfgs, group_size=g, pool=pool, reduce=_steps):
                pass
            rate = steps / (time.perf_counter() - t)
            print(f"{'batched G=' + str(g):<16} {rate:>12,.0f} drone-steps/s {rate / base:6.2f}x")


if __name__ == "__main__":
    main()
