"""Which drag force each bundled airframe feels, and which part makes it (docs/robustness.md's table).

For each airframe hovering level (hover thrusts applied) in a horizontal wind along body +x, and
climbing at the same speed in still air, prints the body drag (MuJoCo's fluid model on the
airframe's fluid elements, :mod:`quad_mj.plant.drag`) and the rotor drag (-k_r T_i times the in-plane
airspeed), in N and as a fraction of the weight, and the agreement of the kernel with MuJoCo's own
``qfrc_passive`` (opt.wind set) over random states.

usage: python scripts/drag_table.py [--speeds 3 6]
"""

from __future__ import annotations

import argparse

import mujoco
import numpy as np

from quad_mj.paths import resolve_model
from quad_mj.plant.drag import AIR_DENSITY, AIR_VISCOSITY, DragCfg, drag_loads, drag_params
from quad_mj.vehicle.airframe import airframe_from_model
from quad_mj.vehicle.mjcf import load_model

NAMES = ("paper_quad", "x2", "cf2", "x250", "hex_x")


def force(m: mujoco.MjModel, bid: int, va: int, vel: np.ndarray, wind: np.ndarray, afrc: np.ndarray,
          cfg: DragCfg) -> np.ndarray:
    d = mujoco.MjData(m)
    d.qvel[va : va + 3] = vel
    mujoco.mj_forward(m, d)
    xf, tmp = np.zeros(6), np.zeros(6)
    drag_loads(d.qvel, va, d.xmat.reshape(-1), 9 * bid, wind, 0, afrc, 0, drag_params(m, bid, cfg), 0, tmp, 0, xf, 0)
    return xf


def agreement(m: mujoco.MjModel, bid: int, va: int, n: int = 50) -> float:
    """Largest |kernel - MuJoCo| / max|MuJoCo| of the generalized fluid force over n random states in wind."""
    rng = np.random.default_rng(0)
    m.opt.density, m.opt.viscosity = AIR_DENSITY, AIR_VISCOSITY
    worst = 0.0
    qa = int(m.jnt_qposadr[m.body_jntadr[bid]])
    for _ in range(n):
        wind = rng.normal(0.0, 4.0, 3)
        m.opt.wind[:] = wind
        d = mujoco.MjData(m)
        q = rng.normal(size=4)
        d.qpos[qa + 3 : qa + 7] = q / np.linalg.norm(q)
        d.qvel[va : va + 6] = np.concatenate([rng.normal(0.0, 5.0, 3), rng.normal(0.0, 3.0, 3)])
        mujoco.mj_forward(m, d)
        xf, tmp = np.zeros(6), np.zeros(6)
        drag_loads(d.qvel, va, d.xmat.reshape(-1), 9 * bid, wind, 0, d.actuator_force, 0,
                   drag_params(m, bid, DragCfg(body=True)), 0, tmp, 0, xf, 0)
        ours = np.zeros(m.nv)
        mujoco.mj_applyFT(m, d, xf[:3], xf[3:], d.xipos[bid], bid, ours)
        worst = max(worst, float(np.abs(ours - d.qfrc_passive).max() / np.abs(d.qfrc_passive).max()))
    m.opt.density = m.opt.viscosity = 0.0
    m.opt.wind[:] = 0.0
    return worst


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speeds", type=float, nargs="+", default=[3.0, 6.0])
    a = ap.parse_args()
    print("| airframe | weight N | k_r s/m | " + " | ".join(
        f"{v:g} m/s wind: body / rotor drag N (% weight) | {v:g} m/s climb: body N" for v in a.speeds)
        + " | kernel vs MuJoCo (max rel.) |")
    print("| --- " * (4 + 2 * len(a.speeds)) + "|")
    for name in NAMES:
        m = load_model(resolve_model(name))
        af = airframe_from_model(m)
        bid, va = af.body_id, af.qvel_adr
        m.opt.density = m.opt.viscosity = 0.0  # the kernel's drag alone (x2's MJCF sets MuJoCo's own)
        k = float(m.numeric("quad_mj/rotor_drag").data[0])
        afrc = np.zeros(m.nu)
        for r, c in zip(af.rotors, af.hover_command):
            afrc[r.actuator_id] = c
        cells = []
        for v in a.speeds:
            wind = np.array([v, 0.0, 0.0])
            body = np.linalg.norm(force(m, bid, va, np.zeros(3), wind, afrc, DragCfg(body=True))[:3])
            rotor = np.linalg.norm(force(m, bid, va, np.zeros(3), wind, afrc, DragCfg(rotor=True))[:3])
            climb = np.linalg.norm(force(m, bid, va, np.array([0.0, 0.0, v]), np.zeros(3), afrc,
                                         DragCfg(body=True))[:3])
            w = af.weight
            cells.append(f"{body:.3g} ({100 * body / w:.2g} %) / {rotor:.3g} ({100 * rotor / w:.2g} %) | {climb:.3g}")
        print(f"| {name} | {af.weight:.4g} | {k:g} | " + " | ".join(cells) + f" | {agreement(m, bid, va):.1e} |")


if __name__ == "__main__":
    main()
