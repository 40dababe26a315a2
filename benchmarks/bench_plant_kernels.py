"""What the realistic-plant kernels add to a physics step, measured side by side in one process.

Per bundled airframe: the bare ``mj_step`` (N steps in one C call), and a compiled loop of the
per-step kernels the runner calls for one lane: :func:`quad_mj.plant.drag.drag_loads` (body drag:
MuJoCo's fluid model on the airframe's fluid elements, plus rotor drag, reading a wind row of a
chunk array) and :func:`quad_mj.plant.sensors.sense_lane` (the onboard preset with a 2-tick delay, run
every step as at a 1 kHz control rate). Prints us/step and the ratio to ``mj_step``.

    python benchmarks/bench_plant_kernels.py [--steps 200000]
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

from quad_mj.jit import njit
from quad_mj.paths import resolve_model
from quad_mj.plant.drag import DragCfg, drag_loads, drag_params
from quad_mj.plant.sensors import Sensors, SensorsCfg, sense_lane
from quad_mj.vehicle.airframe import airframe_from_model
from quad_mj.vehicle.mjcf import load_model


@njit
def _lane_loop(n: int, qvel: np.ndarray, va: int, xmat: np.ndarray, xa: int, wind: np.ndarray, afrc: np.ndarray,
               P: np.ndarray, tmp: np.ndarray, xfrc: np.ndarray, fa: int, st: np.ndarray, W: np.ndarray,
               noise: np.ndarray, out: np.ndarray) -> None:
    K = wind.shape[0] // 3
    for k in range(n):
        drag_loads(qvel, va, xmat, xa, wind, 3 * (k % K), afrc, 0, P, 0, tmp, 0, xfrc, fa)
        sense_lane(st, 0, W, 0, noise, 15 * (k % K), k, out, 0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200000)
    n = ap.parse_args().steps
    print("| airframe | fluid elements | rotors | mj_step us | drag + sensors us | ratio |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name in ("paper_quad", "x2", "cf2", "x250", "hex_x"):
        m = load_model(resolve_model(name))
        af = airframe_from_model(m)
        m.opt.density = m.opt.viscosity = 0.0
        d = mujoco.MjData(m)
        d.qpos[af.qpos_adr + 2] = 1.0
        d.ctrl[: af.nu] = af.hover_command
        mujoco.mj_forward(m, d)
        P = drag_params(m, af.body_id, DragCfg(body=True, rotor=True))
        wind = np.random.default_rng(0).normal(0.0, 2.0, (1000, 3)).reshape(-1)
        s = Sensors(SensorsCfg(preset="onboard", delay_ticks=2), 0.001, np.random.default_rng(0))
        W = np.zeros(s.block_size)
        s.fill_block(W, 0)
        noise = s.draw(1000)
        st, out, tmp = np.zeros(20), np.zeros(20), np.zeros(6)
        st[16] = 1.0
        xf = d.xfrc_applied.reshape(-1).copy()
        args = (d.qvel, af.qvel_adr, d.xmat.reshape(-1), 9 * af.body_id, wind, d.actuator_force, P, tmp, xf,
                6 * af.body_id, st, W, noise, out)
        _lane_loop(10, *args)  # compile
        kern, bare = [], []
        for _ in range(3):
            t = time.perf_counter()
            _lane_loop(n, *args)
            kern.append((time.perf_counter() - t) / n * 1e6)
            t = time.perf_counter()
            mujoco.mj_step(m, d, n // 10)
            bare.append((time.perf_counter() - t) / (n // 10) * 1e6)
        k, b = sorted(kern)[1], sorted(bare)[1]
        print(f"| {name} | {int(P[4])} | {int(P[5])} | {b:.2f} | {k:.2f} | {k / b:.2f} |")


if __name__ == "__main__":
    main()
