"""Closed loop vs bare physics, measured side by side in one process.

Prints, per controller and control rate, the time per physics step of the bare ``mj_step``
on the same model and of the closed loop (controller in the control callback, disturbances,
events, logging), their ratio, the real-time factor of the paper's 20 s scenario, and a
profile summary of where the closed-loop time goes (``--profile``).

Two bare references, both on the run's own MjModel/MjData (no callback, hover command):
``bare us`` a Python loop of ``mj_step`` (one call per step: the reference of the issue's
<= 2.5x target and of earlier runs of this script) and ``bare-n us`` one
``mj_step(m, d, n)`` call (no Python per step: the physics alone; the closed loop also
steps in such stretches). Each of ``--repeat`` rounds times the two bare loops and the
closed loop back to back; the columns are the medians over the rounds and the ratios the
medians of the rounds' ratios, so the machine's drift cancels. Times are the process's CPU
time (``--clock cpu``, the default; the wall clock also counts the time other processes
hold the core) or the wall clock (``--clock wall``).

The path column says which loop ran: ``compiled`` (the runner's compiled step runs the
controller's kernel) or ``python`` (the controller's Python ``update`` between the step's
compiled halves, as for a user controller written in Python). ``--python-path`` adds, per
controller and rate, a row for the same controller forced onto the Python path: a subclass
that overrides ``update`` (:func:`quad_mj.controllers.base.runs_compiled` is then False).
``--set KEY=VALUE`` (repeatable) overrides a config key for every run (e.g. the realistic
plant's effects).

    python benchmarks/bench_closed_loop.py [--repeat 3] [--controllers gftsm_rbf,gftsm,pid,se3]
        [--rates 1000,500,250] [--python-path] [--clock cpu|wall] [--profile] [--set KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import statistics
import time
from collections.abc import Callable
from typing import Any

import mujoco

from quad_mj.config import load_config
from quad_mj.controllers.base import Controller
from quad_mj.sim.simulation import Simulation

TARGET = 2.5
"""The issue's bound: closed loop / bare ``mj_step`` at 1 kHz physics and control."""


def python_path(sim: Simulation) -> Controller:
    """A fresh instance of ``sim``'s controller class whose ``update`` is overridden in a
    subclass (same numbers, but the runner calls it from Python every tick)."""
    cls = type(sim.controller)

    def update(self: Any, t: float, state: Any, ref: Any) -> None:
        cls.update(self, t, state, ref)

    sub = type(f"{cls.__name__}InPython", (cls,), {"update": update})
    try:
        from quad_mj.controllers.base import make_controller
    except ImportError:  # the pre-runner tree (for before/after runs): constructors took (airframe, cfg, dt)
        return sub(sim.airframe, sim.cfg.controller, sim.dt_control)
    return make_controller(sub, sim.airframe, sim.cfg.controller, sim.dt_control)


def path_of(sim: Simulation) -> str:
    """'compiled' or 'python': which loop runs ``sim``'s controller."""
    compiled = getattr(sim, "compiled", None)
    if compiled is None:  # the pre-runner tree named it _lean
        compiled = getattr(sim, "_lean", False)
    return "compiled" if compiled else "python"


def bare_loop(sim: Simulation, clock: Callable[[], float]) -> float:
    """A Python loop of ``mj_step`` on ``sim``'s model, hovering, ``n_steps`` steps: us/step."""
    m, d, n = sim.model, sim.data, sim.n_steps
    mujoco.mj_resetData(m, d)
    d.ctrl[:] = sim.airframe.hover_command
    step = mujoco.mj_step
    t = clock()
    for _ in range(n):
        step(m, d)
    return (clock() - t) / n * 1e6


def bare_n(sim: Simulation, clock: Callable[[], float]) -> float:
    """One ``mj_step(m, d, n_steps)`` call on ``sim``'s model, hovering: us/step."""
    m, d, n = sim.model, sim.data, sim.n_steps
    mujoco.mj_resetData(m, d)
    d.ctrl[:] = sim.airframe.hover_command
    t = clock()
    mujoco.mj_step(m, d, n)
    return (clock() - t) / n * 1e6


def closed_loop(sim: Simulation, clock: Callable[[], float]) -> float:
    """The whole run of ``sim`` from t = 0: us/physics step."""
    sim.reset()
    t = clock()
    sim.run()
    return (clock() - t) / sim.n_steps * 1e6


def measure(sim: Simulation, repeat: int, clock: Callable[[], float]) -> dict[str, float]:
    """``repeat`` rounds of (bare loop, bare-n, closed loop), after one warm-up run; medians."""
    sim.run()  # compile (or load from the cache), warm the caches
    rounds = [(bare_loop(sim, clock), bare_n(sim, clock), closed_loop(sim, clock)) for _ in range(repeat)]
    med = statistics.median
    return {"bare": med(r[0] for r in rounds), "bare_n": med(r[1] for r in rounds),
            "loop": med(r[2] for r in rounds), "ratio": med(r[2] / r[0] for r in rounds),
            "ratio_n": med(r[2] / r[1] for r in rounds)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="rounds of (bare, bare-n, closed loop); medians")
    ap.add_argument("--controllers", default="gftsm_rbf,gftsm,pid,se3", help="comma-separated registered names")
    ap.add_argument("--rates", default="1000,500,250", help="control rates, Hz, comma-separated")
    ap.add_argument("--python-path", action="store_true",
                    help="also time each controller forced onto the Python-update path")
    ap.add_argument("--clock", choices=("cpu", "wall"), default="cpu",
                    help="process CPU time (default) or wall-clock time")
    ap.add_argument("--profile", action="store_true", help="print the top of a cProfile of one run")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a config override for every run (repeatable), e.g. the realistic plant's effects")
    args = ap.parse_args()
    clock = time.process_time if args.clock == "cpu" else time.perf_counter
    print("quad-mj closed loop vs bare mj_step, paper scenario (20 s, 1 kHz physics), same process, "
          f"{args.clock} time, medians of {args.repeat}")
    print(f"{'controller':<10} {'control Hz':>10} {'bare us':>8} {'bare-n us':>9} {'loop us':>8} {'ratio':>6} "
          f"{'ratio-n':>7} {'RTF':>7}  path")
    worst: dict[str, float] = {}
    for ctrl in args.controllers.split(","):
        for hz in (int(r) for r in args.rates.split(",")):
            cfg = load_config(overrides=[f"controller.name={ctrl}", f"sim.control_hz={hz}", *args.set])
            sim = Simulation(cfg)
            sims = [sim] + ([Simulation(cfg, controller=python_path(sim))] if args.python_path else [])
            for one in sims:
                r = measure(one, args.repeat, clock)
                rtf = 1e6 / (r["loop"] * cfg.sim.physics_hz)
                path = path_of(one)
                print(f"{ctrl:<10} {hz:>10} {r['bare']:8.2f} {r['bare_n']:9.2f} {r['loop']:8.2f} {r['ratio']:6.2f} "
                      f"{r['ratio_n']:7.2f} {rtf:6.0f}x  {path}")
                if hz == cfg.sim.physics_hz and path == "compiled":
                    worst[ctrl] = r["ratio"]
    if worst:
        top = max(worst, key=worst.__getitem__)
        verdict = "within" if worst[top] <= TARGET else "ABOVE"
        print(f"\ncompiled, 1 kHz control: loop/bare at most {worst[top]:.2f}x ({top}), {verdict} the "
              f"{TARGET:g}x target for {', '.join(worst)}")
    if args.profile:
        sim = Simulation(load_config(overrides=["sim.duration=5"]))
        pr = cProfile.Profile()
        pr.runcall(sim.run)
        s = io.StringIO()
        pstats.Stats(pr, stream=s).sort_stats("tottime").print_stats(12)
        print("\nwhere the time goes (gftsm_rbf, 1 kHz control, cProfile tottime):")
        print("\n".join(s.getvalue().splitlines()[6:22]))


if __name__ == "__main__":
    main()
