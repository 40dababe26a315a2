"""The native control callback and the physics-only model, measured side by side in one process.

1. Per physics step on one vehicle (``models/paper_quad``, Euler, 1 ms): bare ``mj_step``;
   the native callback (``quad_mj.sim.native``) around a step function that only counts; a
   bare numba cfunc that does nothing (what MuJoCo's call costs); the Python callback
   calling the same jitted step (``NativeCallback.python_callback``).
2. Threads: 1 and 2 threads, each stepping its own MjData with ``mj_step(m, d, n)``,
   native vs Python callback (aggregate steps/s; the GIL serialises the Python one).
3. ``mujoco.rollout.Rollout(nthread=...)`` with the native callback installed.
4. The callback's build time: cold (empty cache folder, a fresh process) and warm.
5. The physics-only model (``quad_mj.vehicle.physics_only``): bare ``mj_step`` per airframe, with
   and without the visual geoms.
6. The paper's closed loop, one vehicle, the runner's compiled step
   (``quad_mj.sim.step.runner_step``): ``Simulation.run`` as it is (a Python callback calling
   the step) vs the same run through the native callback; then 1 and 2 threads, each flying
   its own ``Simulation.run()``, native vs Python callback.
7. Batches on threads: each group of G vehicles a ``BatchSimulation`` flying
   through the native callback, the groups run by a thread pool, against today's
   ``run_batched`` on processes and the bare MuJoCo floor (``bench_throughput.floor_rates``),
   same configs, same run; the first group's logs are checked against ``BatchSimulation.run``,
   and one group alone shows how much of its time holds the GIL.

    python benchmarks/bench_native.py [--steps 10000] [--repeat 30] [--sections 1,...,7]
        [--runs 64] [--duration 5] [--groups 8,16]
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import json
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from collections.abc import Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor

import mujoco
import numba
import numpy as np
from bench_throughput import configs, floor_rates
from mujoco import rollout

from quad_mj.config import load_config
from quad_mj.jit import njit
from quad_mj.paths import models_dir
from quad_mj.sim import native
from quad_mj.sim.batch import BatchSimulation, run_batched
from quad_mj.sim.callback import control_callback
from quad_mj.sim.runner import Runner
from quad_mj.sim.simulation import Simulation
from quad_mj.vehicle import physics_only

AIRFRAMES = ("paper_quad/quad.xml", "x250/x250.xml", "hex_x/hex_x.xml", "cf2/cf2.xml", "x2/x2.xml")


@njit
def count_step(qpos, qvel, xmat, xfrc, ctrl, afrc, lanes, W, X, clock, dt):  # noqa: ANN001, ANN201
    """The least a step function can do: count its calls."""
    clock[0] += 1


@numba.cfunc(numba.types.void(numba.types.voidptr, numba.types.voidptr))
def _empty(m, d):  # noqa: ANN001, ANN202
    pass


EMPTY = ctypes.cast(_empty.address, ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p))


def _model(path: str, lean: bool = False) -> mujoco.MjModel:
    spec = mujoco.MjSpec.from_file(str(models_dir() / path))
    if lean:
        physics_only.strip_visual_geoms(spec)
    return spec.compile()


def _data(m: mujoco.MjModel) -> mujoco.MjData:
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    return d


def _arrays() -> tuple[np.ndarray, ...]:
    return np.zeros((1, 1), np.int64), np.zeros(1), np.zeros(1), np.zeros(4, np.int64)


def _interleaved(fns: dict, repeat: int, setup=None) -> dict:  # noqa: ANN001
    """Best time of each function, s, measured in rounds (one run of each per round), so
    that a slow spell of the shared machine hits every variant alike; ``setup`` (untimed)
    runs before each."""
    best = {k: float("inf") for k in fns}
    for _ in range(repeat):
        for k, fn in fns.items():
            if setup is not None:
                setup()
            t = time.perf_counter()
            fn()
            best[k] = min(best[k], time.perf_counter() - t)
    return best


def per_step(cb: native.NativeCallback, steps: int, repeat: int) -> None:
    m = _model("paper_quad/quad.xml")
    d = _data(m)
    reg = cb.register(m, d, *_arrays())

    def run(callback: object):  # noqa: ANN202
        def go() -> None:
            mujoco.set_mjcb_control(callback)
            try:
                mujoco.mj_step(m, d, steps)
            finally:
                mujoco.set_mjcb_control(None)
        return go

    t = _interleaved({"bare": run(None), "empty": run(EMPTY), "native": run(cb.pointer),
                      "python": run(cb.python_callback(reg))}, repeat)
    bare, empty, nat, py = (t[k] / steps * 1e6 for k in ("bare", "empty", "native", "python"))
    reg.close()
    print(f"1. one vehicle (paper_quad), us per physics step, best of {repeat} x {steps} steps")
    for name, v in (("bare mj_step", bare), ("empty numba cfunc", empty), ("native callback", nat),
                    ("Python callback", py)):
        print(f"   {name:<22} {v:7.3f} us   (+{v - bare:6.3f} us over bare)")
    print(f"   native overhead / Python overhead: {(nat - bare) / (py - bare):.2f}")


def threads(cb: native.NativeCallback, steps: int, repeat: int) -> None:
    m = _model("paper_quad/quad.xml")
    print(f"2. threads, each its own MjData, mj_step(m, d, {steps}); aggregate physics steps/s")
    datas = [_data(m) for _ in range(2)]
    regs = [cb.register(m, d, *_arrays()) for d in datas]
    by_data = {d._address: cb.python_callback(r) for d, r in zip(datas, regs)}

    def python(m_: mujoco.MjModel, d_: mujoco.MjData) -> None:  # one Python callback, dispatching on the data
        by_data[d_._address](m_, d_)

    pool = ThreadPoolExecutor(2)

    def run(callback: object, nt: int):  # noqa: ANN202
        def go() -> None:
            mujoco.set_mjcb_control(callback)
            try:
                list(pool.map(lambda d: mujoco.mj_step(m, d, steps), datas[:nt]))
            finally:
                mujoco.set_mjcb_control(None)
        return go

    try:
        t = _interleaved({(k, nt): run(c, nt) for k, c in (("native", cb.pointer), ("Python", python))
                          for nt in (1, 2)}, repeat)
    finally:
        pool.shutdown()
        for r in regs:
            r.close()
    for k in ("native", "Python"):
        r1, r2 = steps / t[(k, 1)], 2 * steps / t[(k, 2)]
        print(f"   {k:<8} 1 thread {r1:>11,.0f}   2 threads {r2:>11,.0f}   scaling {r2 / r1:.2f}x")


def rollouts(cb: native.NativeCallback, steps: int, repeat: int) -> None:
    m = _model("paper_quad/quad.xml")
    nbatch = 8
    nstep = max(1, steps // nbatch)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    print(f"3. mujoco.rollout, {nbatch} trajectories x {nstep} steps, steps/s")
    for nt in (1, 2):
        datas = [_data(m) for _ in range(nt)]
        x0 = np.zeros(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, datas[0], x0, spec)
        x0s = np.tile(x0, (nbatch, 1))
        regs = [cb.register(m, d, *_arrays()) for d in datas]
        with rollout.Rollout(nthread=nt) as r:
            def go(callback: object, datas: list = datas, x0s: np.ndarray = x0s) -> None:
                mujoco.set_mjcb_control(callback)
                try:
                    r.rollout(m, datas, x0s, nstep=nstep)
                finally:
                    mujoco.set_mjcb_control(None)
            t = _interleaved({"bare": lambda: go(None), "native": lambda: go(cb.pointer)}, repeat)
        calls = sum(reg.calls() for reg in regs)
        for reg in regs:
            reg.close()
        per = calls / (repeat * nbatch * nstep)
        print(f"   nthread={nt}: no callback {nbatch * nstep / t['bare']:>11,.0f}   native callback "
              f"{nbatch * nstep / t['native']:>11,.0f}   (callback calls per step: {per:.2f})")


def build_times() -> None:
    code = textwrap.dedent("""
        import json, time
        t = time.perf_counter()
        from quad_mj.sim import native
        from quad_mj.jit import njit
        t_import = time.perf_counter() - t

        @njit
        def count(qpos, qvel, xmat, xfrc, ctrl, afrc, lanes, W, X, clock, dt):
            clock[0] += 1

        cb = native.NativeCallback(count)
        print(json.dumps([t_import, cb.build_seconds, cb.from_cache]))
    """)
    with tempfile.TemporaryDirectory() as tmp:
        script = os.path.join(tmp, "step.py")
        with open(script, "w") as f:
            f.write(code)
        env = dict(os.environ, QUAD_MJ_CACHE_DIR=os.path.join(tmp, "cache"))
        out = [json.loads(subprocess.run([sys.executable, script], capture_output=True, text=True, env=env,
                                         check=True).stdout.strip().splitlines()[-1]) for _ in range(2)]
    print("4. building the native callback around a trivial step, fresh processes")
    for label, (ti, tb, hit) in zip(("cold cache", "warm cache"), out):
        print(f"   {label}: import quad_mj.sim.native {ti:.2f} s, build {tb:.2f} s (from cache: {hit})")


def lean_models(steps: int, repeat: int) -> None:
    print(f"5. physics-only model: bare mj_step us per step (best of {repeat} x {steps})")
    for path in AIRFRAMES:
        md = [(m, _data(m)) for m in (_model(path), _model(path, True))]
        t = _interleaved({i: (lambda m=m, d=d: mujoco.mj_step(m, d, steps)) for i, (m, d) in enumerate(md)}, repeat)
        (g0, t0), (g1, t1) = ((md[i][0].ngeom, t[i] / steps * 1e6) for i in (0, 1))
        print(f"   {path:<22} {g0:>2} geoms {t0:6.3f} us   {g1:>2} geoms {t1:6.3f} us   {t0 / t1:5.2f}x")


def _natively(runner: Runner, cb: native.NativeCallback) -> native.Registration:
    """Make ``runner`` step through the native callback around its compiled step (its arrays
    registered; each stretch's inputs X handed over before MuJoCo steps it). The runner then
    installs no callback of its own (nor registers itself natively): run it inside
    :func:`_installed_once`, so that this benchmark's registration is the only one."""
    reg = cb.register(runner.model, runner.data, runner.lanes_table, runner.arena, np.zeros(1), runner.clock)
    runner.before_stretch = lambda r: reg.update(X=r.step_args[8])
    runner.install_callback = False
    return reg


@contextlib.contextmanager
def _installed_once(pointer: object, runners: Sequence[Runner] = ()) -> Iterator[None]:
    """The callback installed once around threads that each step a runner (a runner installs its
    own around every stretch, which threads must not do: the callback is process-global)."""
    for r in runners:
        r.install_callback = False
    with control_callback(pointer):
        yield


def closed_loop(repeat: int, duration: float = 5.0) -> None:
    cfg = load_config(overrides=[f"sim.duration={duration}"])
    cb = native.NativeCallback(Simulation(load_config(overrides=["sim.duration=0.01"])).step_function)
    n = int(round(duration * cfg.sim.physics_hz))
    rounds = max(3, repeat // 5)
    best = {"bare mj_step": np.inf, "Simulation.run (Python callback)": np.inf, "native callback": np.inf}
    for _ in range(rounds):
        sim = Simulation(cfg)
        d0 = mujoco.MjData(sim.model)
        t = time.perf_counter()
        mujoco.mj_step(sim.model, d0, n)
        best["bare mj_step"] = min(best["bare mj_step"], time.perf_counter() - t)
        t = time.perf_counter()
        sim.run()
        best["Simulation.run (Python callback)"] = min(best["Simulation.run (Python callback)"],
                                                       time.perf_counter() - t)
        sim = Simulation(cfg)
        reg = _natively(sim, cb)
        t = time.perf_counter()
        with _installed_once(cb.pointer):
            sim.run()
        best["native callback"] = min(best["native callback"], time.perf_counter() - t)
        reg.close()
    bare = best["bare mj_step"]
    print(f"6. the paper's closed loop (the runner), one vehicle, {duration:g} s at 1 kHz, us per physics step "
          f"(best of {rounds})")
    for k, v in best.items():
        print(f"   {k:<34} {v / n * 1e6:7.3f} us   {v / bare:5.2f}x bare mj_step")

    def python(m_: mujoco.MjModel, d_: mujoco.MjData) -> None:  # every runner's compiled call, by its data
        r = by_data[d_._address]
        r.step_function(*r.step_args)

    rates = {}
    for kind in ("native", "Python"):
        for nt in (1, 2):
            best_t = np.inf
            for _ in range(rounds):
                sims = [Simulation(cfg) for _ in range(nt)]
                by_data = {s.data._address: s for s in sims}
                regs = [_natively(s, cb) for s in sims] if kind == "native" else []
                with _installed_once(cb.pointer if kind == "native" else python, sims), ThreadPoolExecutor(nt) as pool:
                    t = time.perf_counter()
                    list(pool.map(lambda s: s.run(), sims))
                    best_t = min(best_t, time.perf_counter() - t)
                for r in regs:
                    r.close()
            rates[(kind, nt)] = nt * n / best_t
    print(f"   threads, each flying its own Simulation.run(), {duration:g} s: drone-steps/s")
    for k in ("native", "Python"):
        r1, r2 = rates[(k, 1)], rates[(k, 2)]
        print(f"   {k:<8} 1 thread {r1:>11,.0f}   2 threads {r2:>11,.0f}   scaling {r2 / r1:.2f}x")


def _same_logs(a: list[dict], b: list[dict]) -> bool:
    return all(x.keys() == y.keys() and all(
        (x[k].tobytes() == y[k].tobytes()) if isinstance(x[k], np.ndarray) else x[k] == y[k] for k in x)
        for x, y in zip(a, b))


def batch_on_threads(runs: int, duration: float, groups: tuple[int, ...], workers: int) -> None:
    cfgs = configs(runs, duration)
    steps = sum(int(round(c.sim.duration * c.sim.physics_hz)) for c in cfgs)
    cb = native.NativeCallback(Simulation(load_config(overrides=["sim.duration=0.01"])).step_function)
    check = cfgs[: groups[0]]
    bs = BatchSimulation(check)
    reg = _natively(bs, cb)
    with _installed_once(cb.pointer):
        logs = bs.run()
    same = _same_logs(logs, BatchSimulation(check).run())
    reg.close()
    print(f"7. batches on threads: {runs} runs x {duration:g} s, drone-steps/s, {workers} threads / processes; "
          f"native logs identical to BatchSimulation.run: {same}")
    from concurrent.futures import ProcessPoolExecutor

    def fly(job: list) -> int:
        b = BatchSimulation(job)
        r = _natively(b, cb)
        try:
            return sum(len(lg["t"]) for lg in b.run())
        finally:
            r.close()

    with ProcessPoolExecutor(max_workers=workers) as procs, ThreadPoolExecutor(workers) as pool:
        list(procs.map(_warm_batch, range(workers)))
        for g in groups:
            jobs = [cfgs[j : j + g] for j in range(0, len(cfgs), g)]
            list(run_batched(cfgs[: g * workers], group_size=g, pool=procs, reduce=_steps))  # warm
            t = time.perf_counter()
            for _ in run_batched(cfgs, group_size=g, pool=procs, reduce=_steps):
                pass
            today = steps / (time.perf_counter() - t)
            with _installed_once(cb.pointer):
                list(pool.map(fly, jobs[:workers]))  # warm: each group model compiled once
                t = time.perf_counter()
                list(pool.map(fly, jobs))
                fast = steps / (time.perf_counter() - t)
                t = time.perf_counter()
                grp = BatchSimulation(jobs[0])
                t_make = time.perf_counter() - t
                r = _natively(grp, cb)
                t_step = [0.0]
                orig = mujoco.mj_step

                def timed(m: mujoco.MjModel, d: mujoco.MjData, nstep: int = 1, orig=orig, t_step=t_step) -> None:  # noqa: ANN001
                    t0 = time.perf_counter()
                    orig(m, d, nstep)
                    t_step[0] += time.perf_counter() - t0

                mujoco.mj_step = timed
                try:
                    t = time.perf_counter()
                    grp.run()
                    t_run = time.perf_counter() - t
                finally:
                    mujoco.mj_step = orig
                    r.close()
            floor = floor_rates(cfgs, g, workers)[True][0]
            print(f"   G={g:<3} today run_batched {today:>11,.0f}   native + threads {fast:>11,.0f} "
                  f"({fast / today:.2f}x)   MuJoCo floor {floor:>11,.0f}   native / floor {fast / floor:.2f}")
            held = t_make + t_run - t_step[0]
            print(f"         one group alone: build {t_make * 1e3:.0f} ms, fly {t_run * 1e3:.0f} ms of which "
                  f"{t_step[0] * 1e3:.0f} ms in mj_step: {held / (t_make + t_run):.0%} of it holds the GIL")


def _warm_batch(_: int) -> None:
    c = configs(2, 0.01)
    BatchSimulation(c).run()


def _steps(cfg: object, log: dict) -> int:
    return len(log["t"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=10000)
    ap.add_argument("--repeat", type=int, default=30)
    ap.add_argument("--runs", type=int, default=64, help="section 7: configs flown")
    ap.add_argument("--duration", type=float, default=5.0, help="section 7: s per run")
    ap.add_argument("--groups", default="8,16", help="section 7: vehicles per group model")
    ap.add_argument("--sections", default="1,2,3,4,5,6,7")
    args = ap.parse_args()
    print(f"MuJoCo {mujoco.__version__}, numba {numba.__version__}, {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.2f} at the start")
    want = {int(x) for x in args.sections.split(",")}
    cb = native.NativeCallback(count_step)
    if 1 in want:
        per_step(cb, args.steps, args.repeat)
    if 2 in want:
        threads(cb, args.steps, args.repeat)
    if 3 in want:
        rollouts(cb, args.steps, args.repeat)
    if 4 in want:
        build_times()
    if 5 in want:
        lean_models(args.steps, args.repeat)
    if 6 in want:
        closed_loop(args.repeat)
    if 7 in want:
        batch_on_threads(args.runs, args.duration, tuple(int(x) for x in args.groups.split(",")), os.cpu_count() or 1)


if __name__ == "__main__":
    main()
