"""Drone-steps per second: one-by-one vs batched, measured side by side in one process.

One-by-one: every config is its own Simulation (one MjData each). Batched: groups of G
vehicles per MjModel (quad_mj.sim.batch), one compiled call per step for the whole group.
Both on ``--workers`` processes (default: every core), the paper's controller
(GFTSM-RBF) and scenario with randomized disturbance scale and mass-drop time, so no
two runs are alike. Target (issue): >= 500,000 drone-steps/s on this 2-core machine.

Beside them, the *bare MuJoCo floor*: ``mujoco.rollout`` of the same group models
(G vehicles in one MjModel, as ``quad_mj.sim.batch`` builds them) made physics-only
(``quad_mj.vehicle.physics_only``), hover commands, no control callback, on every core
(``--workers`` threads): what MuJoCo alone costs per drone-step, which no closed loop
on MuJoCo can beat.

``--in-process`` measures instead, in this one process and in CPU time (``time.process_time``:
on a shared machine the wall clock of a worker pool counts the time other processes hold the
cores), what one batched group costs per vehicle: building the BatchSimulation (us per lane
and physics step of its run) and flying it (us per lane-step), the minimum and the median of
``--repeat`` builds and runs per group size (``--groups``; 1 = one vehicle through the batch).

    python benchmarks/bench_throughput.py [--runs 64] [--duration 5] [--groups 4,8,16,32]
    python benchmarks/bench_throughput.py --in-process [--groups 1,8,16] [--repeat 5] [--duration 5]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from concurrent.futures import ProcessPoolExecutor

import mujoco
import numpy as np
from mujoco import rollout

from quad_mj.config import Config, load_config
from quad_mj.sim.batch import BatchSimulation, run_batched
from quad_mj.sim.simulation import Simulation
from quad_mj.vehicle.airframe import scale_model
from quad_mj.vehicle.mjcf import set_motor_dynamics


def configs(n: int, duration: float, log_every: int = 1) -> list[Config]:
    rng = np.random.default_rng(0)
    out = []
    for _ in range(n):
        scale, drop = rng.uniform(0.5, 2), rng.uniform(0.2 * duration, duration)
        out.append(load_config(overrides=[f"sim.duration={duration}", f"disturbance.scale={scale:.4f}",
                                          f"events.mass_drop.time={drop:.3f}", f"sim.log_every={log_every}"]))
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


def lean_group_model(lane: Simulation, n: int, lean: bool = True) -> mujoco.MjModel:
    """The lane's airframe n times in one MjModel, as quad_mj.sim.batch's group model (copy i's
    names prefixed ``v{i}/``, the same motor dynamics, scales, timestep and integrator),
    without (lean) the geoms that neither collide nor carry mass."""
    # imported here, not at the top: --in-process also runs on the pre-runner tree (before/after)
    from quad_mj.sim.load import INTEGRATORS
    from quad_mj.vehicle.physics_only import strip_visual_geoms

    path, pc, name = str(lane.model_path), lane.cfg.plant, lane.airframe.body_name
    spec = mujoco.MjSpec.from_file(path)
    set_motor_dynamics(spec, pc.motor_tau, pc.motor_dyntype)
    for key in list(spec.keys):
        spec.delete(key)
    for i in range(1, n):
        child = mujoco.MjSpec.from_file(path)
        set_motor_dynamics(child, pc.motor_tau, pc.motor_dyntype)
        spec.worldbody.add_frame().attach_body(child.body(name), f"v{i}/", "")
    if lean:
        strip_visual_geoms(spec)
    m = spec.compile()
    scale_model(m, lane.cfg.model.thrust_scale, lane.cfg.model.inertia_scale)
    m.opt.timestep = 1.0 / lane.cfg.sim.physics_hz
    if lane.cfg.sim.integrator != "model":
        m.opt.integrator = INTEGRATORS[lane.cfg.sim.integrator]
    return m


def floor_rates(cfgs: list[Config], g: int, threads: int, repeat: int = 3) -> dict[bool, tuple[float, int]]:
    """Drone-steps/s of mujoco.rollout over the configs in groups of g (one trajectory per
    group, hover commands, no callback) on ``threads`` threads, best of ``repeat`` (the
    physics-only and the full group model interleaved), with each model's geom count;
    keyed by lean (physics-only)."""
    from quad_mj.sim.load import spin_up  # (see lean_group_model)

    lane = Simulation(cfgs[0])
    nu = lane.airframe.nu
    groups = [cfgs[j : j + g] for j in range(0, len(cfgs), g)]
    nstep = int(round(cfgs[0].sim.duration * cfgs[0].sim.physics_hz))
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    runs = {}
    for lean in (True, False):
        m = lean_group_model(lane, g, lean)
        x0 = np.zeros((len(groups), mujoco.mj_stateSize(m, spec)))
        d = mujoco.MjData(m)
        for b, grp in enumerate(groups):
            mujoco.mj_resetData(m, d)
            for v, c in enumerate(grp):
                (x, y, z), yaw = c.sim.initial_position, c.sim.initial_yaw
                d.qpos[7 * v : 7 * v + 7] = (x, y, z, math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
            d.ctrl[:] = np.tile(lane.airframe.hover_command, m.nu // nu)
            spin_up(m, d, 0, m.nu)
            mujoco.mj_getState(m, d, x0[b], spec)
        ctrl = np.tile(lane.airframe.hover_command, m.nu // nu)[None, None, :]
        runs[lean] = (m, [mujoco.MjData(m) for _ in range(threads)], x0, ctrl)
    best = {True: math.inf, False: math.inf}
    with rollout.Rollout(nthread=threads) as r:
        for m, datas, x0, ctrl in runs.values():
            r.rollout(m, datas, x0[:1], ctrl, nstep=10)  # warm
        for _ in range(repeat):
            for lean, (m, datas, x0, ctrl) in runs.items():
                t = time.perf_counter()
                r.rollout(m, datas, x0, ctrl, nstep=nstep)
                best[lean] = min(best[lean], time.perf_counter() - t)
    n_drones = sum(len(grp) for grp in groups)
    return {lean: (n_drones * nstep / best[lean], runs[lean][0].ngeom) for lean in runs}


def in_process(groups: list[int], duration: float, repeat: int) -> None:
    """Per group size G: CPU us per lane-step of building and of flying one BatchSimulation of G."""
    cfgs = configs(max(groups), duration)
    BatchSimulation(configs(2, 0.01)).run()  # compile (or load from the cache)
    print(f"one process, CPU time, {duration:g} s at 1 kHz per vehicle, min / median of {repeat}")
    print(f"{'group':<8} {'build us/lane-step':>19} {'run us/lane-step':>17} {'drone-steps/s':>14}")
    for g in groups:
        BatchSimulation(cfgs[:g]).run()  # the group model, once
        build, run = [], []
        for _ in range(repeat):
            t0 = time.process_time()
            b = BatchSimulation(cfgs[:g])
            t1 = time.process_time()
            b.run()
            t2 = time.process_time()
            n = g * b.n_steps
            build.append((t1 - t0) / n * 1e6)
            run.append((t2 - t1) / n * 1e6)
        rate = 1e6 / (statistics.median(build) + statistics.median(run))
        print(f"{'G=' + str(g):<8} {min(build):8.3f} / {statistics.median(build):6.3f}  {min(run):7.3f} / "
              f"{statistics.median(run):6.3f} {rate:14,.0f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=64)
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--groups", default="4,8,16,32")
    ap.add_argument("--workers", type=int, default=os.cpu_count())
    ap.add_argument("--in-process", action="store_true",
                    help="one process, CPU time per lane-step of building and flying a group (see above)")
    ap.add_argument("--repeat", type=int, default=5, help="builds and runs per group size with --in-process")
    ap.add_argument("--log-every", type=int, default=1,
                    help="sim.log_every of every run (100: 10 Hz logging at 1 kHz control)")
    args = ap.parse_args()
    if args.in_process:
        in_process([int(x) for x in args.groups.split(",")], args.duration, args.repeat)
        return
    cfgs = configs(args.runs, args.duration, args.log_every)
    steps = sum(int(round(c.sim.duration * c.sim.physics_hz)) for c in cfgs)
    w = args.workers
    print(f"{args.runs} runs x {args.duration:g} s at 1 kHz = {steps:,} drone-steps, {w} worker processes, "
          f"logging every {args.log_every} ticks")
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
            # the same groups on w threads of this process, stepped by the native callback (GIL released)
            list(run_batched(cfgs[: g * w], group_size=g, workers=w, threads=True, reduce=_steps))  # warm
            t = time.perf_counter()
            for _ in run_batched(cfgs, group_size=g, workers=w, threads=True, reduce=_steps):
                pass
            trate = steps / (time.perf_counter() - t)
            print(f"{'  on threads':<16} {trate:>12,.0f} drone-steps/s {trate / base:6.2f}x   "
                  f"({w} threads of one process, native callback; {trate / rate:.2f}x the processes)")
            fl = floor_rates(cfgs, g, w)
            (floor, ngeom), (full, ngeom_full) = fl[True], fl[False]
            print(f"{'  MuJoCo floor':<16} {floor:>12,.0f} drone-steps/s {floor / base:6.2f}x   "
                  f"(bare rollout, physics-only G={g} model, {ngeom} geoms, {w} threads, best of 3; batched = "
                  f"{rate / floor:.2f}x floor)")
            print(f"{'  with visuals':<16} {full:>12,.0f} drone-steps/s {full / base:6.2f}x   "
                  f"(the same with all {ngeom_full} geoms, interleaved: physics-only gains {floor / full:.2f}x)")


if __name__ == "__main__":
    main()
