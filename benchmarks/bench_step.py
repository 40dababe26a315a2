"""What one lane's control costs per physics step, against what MuJoCo's physics costs, in one process.

A group of G vehicles (``quad_mj.sim.batch``, the paper scenario, G different disturbance scales) is
flown to mid-run; then, on that state, side by side and interleaved:

* ``physics``: ``mj_step`` of the group's physics-only model with no callback (hover commands),
  per lane-step: the floor;
* ``step``: the runner's compiled step alone (:func:`quad_mj.sim.step.runner_step`: loads, state
  read-out, the controller's tick, checks, mixer, log row), called as the native callback calls it
  (arrays without reference counts, ``numba.carray``), per lane-step;
* ``tick``: the controller's compiled tick alone, per lane-step.

``step / physics`` is what the closed loop adds to MuJoCo per vehicle; the closed loop can reach
``1 / (1 + step/physics)`` of the bare floor at best. CPU time (``time.process_time``), minimum of
``--repeat`` interleaved rounds; compare code versions by running this file from each checkout, in
turns (these machines drift by tens of per cent within minutes).

    python benchmarks/bench_step.py [--controllers gftsm_rbf,gftsm,pid,se3] [--group 8] [--repeat 5]
"""

from __future__ import annotations

import argparse
import ctypes
import time

import mujoco
import numba
import numpy as np
from numba import carray, types

from quad_mj.config import load_config
from quad_mj.controllers.ticks import controller_tick
from quad_mj.sim.batch import BatchSimulation
from quad_mj.sim.kernels import (
    CK,
    LN,
    PL,
)

_P, _I = ctypes.c_void_p, ctypes.c_int64
_TICK_SIG = types.void(types.int64, types.voidptr, types.int64, types.int64, types.voidptr, types.int64,
                       types.voidptr, types.int64)
_STEP_SIG = types.void(types.int64, types.voidptr, types.int64, types.int64, types.voidptr, types.int64,
                       types.voidptr, types.int64, types.voidptr, types.voidptr, types.voidptr, types.voidptr,
                       types.voidptr, types.voidptr, types.voidptr, types.int64, types.int64, types.int64,
                       types.int64, types.int64, types.float64)


def _loops(step: object) -> tuple[object, object]:
    """(tick loop, step loop) as C functions over raw pointers (no reference counting, as natively)."""

    @numba.cfunc(_TICK_SIG)
    def tick(n, lp, g, nl, wp, nw, xp, nx):  # noqa: ANN001, ANN202
        lanes = carray(lp, (g, nl), dtype=np.int64)
        W = carray(wp, (nw,), dtype=np.float64)
        X = carray(xp, (nx,), dtype=np.float64)
        for _ in range(n):
            for v in range(g):
                controller_tick(lanes[v, LN.kind], W, lanes[v, LN.plant] + PL.state, X, lanes[v, LN.ref], W,
                                lanes[v, LN.ctrl])

    @numba.cfunc(_STEP_SIG)
    def whole(n, lp, g, nl, wp, nw, xp, nx, qp, vp, mp, fp, cp, ap, kp, nq, nv, nb, nu, nk, dt):  # noqa: ANN001, ANN202
        lanes = carray(lp, (g, nl), dtype=np.int64)
        W = carray(wp, (nw,), dtype=np.float64)
        X = carray(xp, (nx,), dtype=np.float64)
        qpos, qvel = carray(qp, (nq,), dtype=np.float64), carray(vp, (nv,), dtype=np.float64)
        xmat, xfrc = carray(mp, (nb * 9,), dtype=np.float64), carray(fp, (nb * 6,), dtype=np.float64)
        ctrl, afrc = carray(cp, (nu,), dtype=np.float64), carray(ap, (nu,), dtype=np.float64)
        clock = carray(kp, (nk,), dtype=np.int64)
        for _ in range(n):  # the same control tick again and again (no log row: tick 1 of log_every 100)
            clock[CK.calls], clock[CK.step], clock[CK.ticks], clock[CK.ri] = 0, 0, 1, 0
            step(qpos, qvel, xmat, xfrc, ctrl, afrc, lanes, W, X, clock, dt)

    tick_c = ctypes.CFUNCTYPE(None, _I, _P, _I, _I, _P, _I, _P, _I)(tick.address)
    step_c = ctypes.CFUNCTYPE(None, _I, _P, _I, _I, _P, _I, _P, _I, _P, _P, _P, _P, _P, _P, _P, _I, _I, _I, _I, _I,
                              ctypes.c_double)(whole.address)
    return tick_c, step_c


def measure(controller: str, g: int, n: int, repeat: int) -> tuple[float, float, float]:
    """(physics, step, tick) CPU us per lane-step, minima of ``repeat`` interleaved rounds."""
    cfgs = [load_config(overrides=[f"controller.name={controller}", "sim.duration=5", "sim.log_every=100",
                                   f"disturbance.scale={0.5 + 0.1 * i}"]) for i in range(g)]
    b = BatchSimulation(cfgs)
    b.advance(2500)
    b._prepare_inputs(b.step_index, b.step_index + 10)  # noqa: SLF001 (the chunk inputs of one tick)
    lanes, W, X, clock, d = b.lanes_table, b.arena, b._X, b.clock, b.data  # noqa: SLF001
    tick_c, step_c = _loops(b._step_mod.runner_step)  # noqa: SLF001
    xm, xf = d.xmat.reshape(-1), d.xfrc_applied.reshape(-1)
    a_tick = (lanes.ctypes.data, g, lanes.shape[1], W.ctypes.data, W.size, X.ctypes.data, X.size)
    a_step = a_tick + (d.qpos.ctypes.data, d.qvel.ctypes.data, xm.ctypes.data, xf.ctypes.data, d.ctrl.ctypes.data,
                       d.actuator_force.ctypes.data, clock.ctypes.data, d.qpos.size, d.qvel.size, xm.size // 9,
                       d.ctrl.size, clock.size, float(b.model.opt.timestep))
    m = b.model
    bare = mujoco.MjData(m)
    bare.qpos[:], bare.qvel[:], bare.ctrl[:] = d.qpos, d.qvel, d.ctrl
    W0, c0 = W.copy(), clock.copy()
    tick_c(10, *a_tick)
    step_c(10, *a_step)
    W[:], clock[:] = W0, c0
    best = [np.inf, np.inf, np.inf]
    mujoco.set_mjcb_control(None)
    for _ in range(repeat):
        t = time.process_time()
        mujoco.mj_step(m, bare, n)
        best[0] = min(best[0], time.process_time() - t)
        t = time.process_time()
        step_c(n, *a_step)
        best[1] = min(best[1], time.process_time() - t)
        W[:], clock[:] = W0, c0
        t = time.process_time()
        tick_c(n, *a_tick)
        best[2] = min(best[2], time.process_time() - t)
        W[:] = W0
    return tuple(x / (n * g) * 1e6 for x in best)  # type: ignore[return-value]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--controllers", default="gftsm_rbf,gftsm,pid,se3")
    ap.add_argument("--group", type=int, default=8, help="vehicles per model")
    ap.add_argument("--steps", type=int, default=5000, help="calls per timed round")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    print(f"G={args.group}, CPU us per lane-step, minima of {args.repeat} interleaved rounds of {args.steps} steps")
    print(f"{'controller':<10} {'physics':>8} {'step':>7} {'tick':>7} {'step/physics':>13} {'best closed/floor':>18}")
    for c in args.controllers.split(","):
        phys, step, tick = measure(c, args.group, args.steps, args.repeat)
        print(f"{c:<10} {phys:8.3f} {step:7.3f} {tick:7.3f} {step / phys:13.2f} {1 / (1 + step / phys):18.2f}")


if __name__ == "__main__":
    main()
