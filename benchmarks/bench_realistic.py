"""The realistic plant's cost: the one-vehicle closed loop against a bare ``mj_step``, with every
effect on and with every effect off, and (effects off) against an older checkout of quad-mj.

Each configuration runs in its own long-lived worker process; the rounds are interleaved (one
round of every worker, then the next round), and every round measures, in the worker, CPU time
(``time.process_time``) of

* the bare physics on the simulation's own compiled model (its actuators, with the motor
  filters when set), two ways: ``bare C``, ``mujoco.mj_step(model, data, nstep=N)`` (one C call,
  no Python per step: the floor), and ``bare Py``, a Python loop of ``mujoco.mj_step(model, data)``
  (what ``benchmarks/bench_closed_loop.py`` and docs/ quote as "bare mj_step"), and
* the closed loop: ``Simulation.run()`` of the paper scenario (20 s, 1 kHz physics and control,
  the compiled GFTSM-RBF cascade), per physics step.

Printed: per configuration, the median over rounds of the per-round ratios loop / bare, and, for
``--old PYTHON``, the median of the per-round ratio (this checkout's loop / bare C) / (the old
checkout's loop / bare C) with effects off (each normalised by its own bare step, so the load on
a shared machine cancels). A round flies the 20 s scenario ``--runs`` times (default 3).

    python benchmarks/bench_realistic.py [--rounds 7] [--old /work/old/.venv/bin/python]

"All effects on" is: first-order motors (20 ms), 6 m/s wind with moderate Dryden turbulence
and a 4 m/s gust, body and rotor drag, the onboard sensor preset with a 2-tick delay, the
controller's nominal mass 1.3x and inertia 1.3x the plant's, a 1 cm CoM offset.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time

ALL_ON = ["plant.motor_tau=0.02", "wind.speed=6", "wind.turbulence=moderate", "wind.gusts[0].amplitude=4",
          "drag.body=true", "drag.rotor=true", "sensors.preset=onboard", "sensors.delay_ticks=2",
          "controller.nominal.mass_scale=1.3", "controller.nominal.inertia_scale=1.3",
          "plant.com_offset=[0.01,0,0]"]


def worker(overrides: list[str], runs: int) -> None:
    """Serve rounds on stdin ("go" per line): one JSON line of CPU us/step (bare, loop) each."""
    import mujoco

    from quad_mj.config import load_config
    from quad_mj.sim.simulation import Simulation

    sim = Simulation(load_config(overrides=overrides))
    sim.run()  # compile and warm up
    m, d = sim.model, sim.data
    n_bare = 20000 * runs
    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        if line.strip() != "go":
            break
        mujoco.mj_resetData(m, d)
        d.ctrl[:] = sim.airframe.hover_command
        t = time.process_time()
        mujoco.mj_step(m, d, nstep=n_bare)
        bare = (time.process_time() - t) / n_bare * 1e6
        mujoco.mj_resetData(m, d)
        d.ctrl[:] = sim.airframe.hover_command
        step = mujoco.mj_step
        t = time.process_time()
        for _ in range(n_bare):
            step(m, d)
        bare_py = (time.process_time() - t) / n_bare * 1e6
        loop = 0.0
        for _ in range(runs):
            sim.reset()
            t = time.process_time()
            sim.run()
            loop += time.process_time() - t
        loop = loop / (runs * sim.n_steps) * 1e6
        print(json.dumps({"bare": bare, "bare_py": bare_py, "loop": loop}), flush=True)


class Worker:
    """A worker process of this file (``python`` may be another checkout's interpreter)."""

    def __init__(self, python: str, overrides: list[str], runs: int) -> None:
        self.p = subprocess.Popen([python, __file__, "--worker", json.dumps(overrides), "--runs", str(runs)],
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        self._read()

    def _read(self) -> dict:
        assert self.p.stdout is not None
        line = self.p.stdout.readline()
        if not line:
            raise SystemExit(f"bench_realistic: a worker ({self.p.args[0]}) ended early")
        return json.loads(line)

    def round(self) -> dict:
        assert self.p.stdin is not None
        self.p.stdin.write("go\n")
        self.p.stdin.flush()
        return self._read()

    def close(self) -> None:
        assert self.p.stdin is not None
        self.p.stdin.close()
        self.p.wait()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--runs", type=int, default=3, help="20 s flights per round")
    ap.add_argument("--old", metavar="PYTHON", action="append", default=[],
                    help="the interpreter of an older checkout (effects off there); repeatable")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker is not None:
        worker(json.loads(a.worker), a.runs)
        return
    workers = {"all effects on": Worker(sys.executable, ALL_ON, a.runs),
               "effects off": Worker(sys.executable, [], a.runs)}
    olds = {f"effects off, old {i}" if len(a.old) > 1 else "effects off, old checkout": py
            for i, py in enumerate(a.old)}
    for k, py in olds.items():
        workers[k] = Worker(py, [], a.runs)
    res: dict[str, list[dict]] = {k: [] for k in workers}
    for _ in range(a.rounds):
        for k, w in workers.items():
            res[k].append(w.round())
    for w in workers.values():
        w.close()
    print(f"one vehicle, paper scenario (20 s, 1 kHz), gftsm_rbf; CPU time; {a.rounds} interleaved rounds")
    print(f"{'configuration':<28} {'bare C us':>9} {'bare Py us':>10} {'loop us':>8} {'loop/bare C':>11} "
          f"{'loop/bare Py':>12}  (medians of rounds)")
    ratio = {}
    for k, rs in res.items():
        ratio[k] = [r["loop"] / r["bare"] for r in rs]
        med = {f: statistics.median(r[f] for r in rs) for f in ("bare", "bare_py", "loop")}
        print(f"{k:<28} {med['bare']:9.2f} {med['bare_py']:10.2f} {med['loop']:8.2f} "
              f"{statistics.median(ratio[k]):11.2f} {statistics.median(r['loop'] / r['bare_py'] for r in rs):12.2f}")
    for k, py in olds.items():
        rel = [n / o for n, o in zip(ratio["effects off"], ratio[k])]
        print(f"effects off, this checkout / {k.removeprefix('effects off, ')} ({py}) (ratio of loop/bare C, median "
              f"of rounds): {statistics.median(rel):.3f} (rounds: {', '.join(f'{v:.3f}' for v in rel)})")


if __name__ == "__main__":
    main()
