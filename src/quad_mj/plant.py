"""Compiled per-step kernels of the closed loop: state read-out, plant loads, logging.

Each is a plain function on float64 arrays (MjData views and the simulation's flat
workspace), compiled by :func:`quad_mj.jit.njit`. :func:`closed_loop_step` fuses
them with the built-in controllers' :func:`~quad_mj.controllers.cascade.cascade_step`
and the mixer into one call per physics step; the interpreted path of
:class:`~quad_mj.simulation.Simulation` (any other controller) calls the same
pieces one by one, so both give the same numbers.

Workspace ``SW`` layout (:func:`sim_views`): ST (20,) state in
:class:`quad_mj.types.State` slot order; LP (24,) loads [disturbance on, true mass kg,
Ix, Iy, Iz, gyro h = I_r Omega_r, amplitude (6), omega (6), phase (6)]; COM (4,)
[offset on, CoM offset in the body frame (3) m]; BOX (6,) [min xyz, max xyz] m;
FLAGS (2,) [last mixer clip, spare]; LOFF (4,) [on, r (3)]: the vehicle's CoM relative
to its free body's own CoM, body frame, m (where the disturbance force must act); then
the mixer: P (nu, 4), lo, hi (nu,), scratch (2, nu).
"""

from __future__ import annotations

import math

import numpy as np

from quad_mj.controllers.cascade import O_PITCHD, O_ROLLD, O_TX, O_TY, O_TZ, O_UT, O_YAWD, cascade_step, workspace_views
from quad_mj.jit import njit
from quad_mj.mixer import mix_kernel

__all__ = ["sim_size", "sim_views_py", "read_state", "apply_loads", "log_row", "closed_loop_step",
           "OK", "NONFINITE_STATE", "OUT_OF_BOX", "NONFINITE_OUTPUT"]

OK, NONFINITE_STATE, OUT_OF_BOX, NONFINITE_OUTPUT = 0, 1, 2, 3
_BASE = 20 + 24 + 4 + 6 + 2 + 4


def sim_size(nu: int) -> int:
    """Length of the workspace for nu actuators."""
    return _BASE + 4 * nu + 2 * nu + 2 * nu


def sim_views_py(SW: np.ndarray, nu: int) -> dict[str, np.ndarray]:
    """The named views of the workspace (Python side; same offsets as :func:`sim_views`)."""
    ST, LP, COM, BOX, FLAGS, P, lo, hi, scr = sim_views(SW, nu)
    return {"ST": ST, "LP": LP, "COM": COM, "BOX": BOX, "FLAGS": FLAGS, "LOFF": SW[56:60], "P": P, "lo": lo,
            "hi": hi, "scratch": scr}


@njit
def sim_views(SW: np.ndarray, nu: int) -> tuple:
    ST = SW[0:20]
    LP = SW[20:44]
    COM = SW[44:48]
    BOX = SW[48:54]
    FLAGS = SW[54:56]
    o = 60
    P = SW[o : o + 4 * nu].reshape((nu, 4))
    o += 4 * nu
    lo = SW[o : o + nu]
    o += nu
    hi = SW[o : o + nu]
    o += nu
    scr = SW[o : o + 2 * nu].reshape((2, nu))
    return ST, LP, COM, BOX, FLAGS, P, lo, hi, scr


@njit
def read_state(t: float, qpos: np.ndarray, qvel: np.ndarray, xmat: np.ndarray, COM: np.ndarray,
               ST: np.ndarray) -> None:
    """Fill ST from the free joint's qpos (7,), qvel (6,) and the body's xmat (9,).

    Position and velocity are the CoM's (world); Euler angles ZYX from the wxyz
    quaternion; Euler rates = W(roll, pitch) @ omega_body.
    """
    x, y, z = qpos[0], qpos[1], qpos[2]
    qw, qx, qy, qz = qpos[3], qpos[4], qpos[5], qpos[6]
    vx, vy, vz = qvel[0], qvel[1], qvel[2]
    p, q, r = qvel[3], qvel[4], qvel[5]
    if COM[0] != 0.0:
        R = xmat
        ox, oy, oz = COM[1], COM[2], COM[3]
        wx = R[0] * p + R[1] * q + R[2] * r
        wy = R[3] * p + R[4] * q + R[5] * r
        wz = R[6] * p + R[7] * q + R[8] * r
        cx = R[0] * ox + R[1] * oy + R[2] * oz
        cy = R[3] * ox + R[4] * oy + R[5] * oz
        cz = R[6] * ox + R[7] * oy + R[8] * oz
        x, y, z = x + cx, y + cy, z + cz
        vx, vy, vz = vx + wy * cz - wz * cy, vy + wz * cx - wx * cz, vz + wx * cy - wy * cx
    roll = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    sp = 2.0 * (qw * qy - qz * qx)
    pitch = math.asin(1.0 if sp > 1.0 else (-1.0 if sp < -1.0 else sp))
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    sr, cr = math.sin(roll), math.cos(roll)
    cp, tp = math.cos(pitch), math.tan(pitch)
    ST[0] = t
    ST[1], ST[2], ST[3], ST[4], ST[5], ST[6] = x, y, z, vx, vy, vz
    ST[7], ST[8], ST[9] = roll, pitch, yaw
    ST[10] = p + (sr * q + cr * r) * tp
    ST[11] = cr * q - sr * r
    ST[12] = (sr * q + cr * r) / cp
    ST[13], ST[14], ST[15] = p, q, r
    ST[16], ST[17], ST[18], ST[19] = qw, qx, qy, qz


@njit
def apply_loads(t: float, qvel: np.ndarray, xmat: np.ndarray, LP: np.ndarray, LO: np.ndarray,
                xfrc: np.ndarray) -> None:
    """Write the paper's disturbances and the rotor gyroscopic torque into xfrc (6,).

    Force m_true (d4, d5, d6) in the world frame at the vehicle's CoM (LO: its offset
    from the body's own CoM, where MuJoCo applies xfrc_applied); torque
    I (d1, d2, d3) - omega x (0, 0, I_r Omega_r) in the body frame, rotated to world.
    d_k = a_k sin(w_k t + p_k) (scale folded into a_k).
    """
    h = LP[5]
    bx = -qvel[4] * h
    by = qvel[3] * h
    tz = 0.0
    if LP[0] != 0.0:
        m = LP[1]
        d0 = LP[6] * math.sin(LP[12] * t + LP[18])
        d1 = LP[7] * math.sin(LP[13] * t + LP[19])
        d2 = LP[8] * math.sin(LP[14] * t + LP[20])
        xfrc[0] = m * LP[9] * math.sin(LP[15] * t + LP[21])
        xfrc[1] = m * LP[10] * math.sin(LP[16] * t + LP[22])
        xfrc[2] = m * LP[11] * math.sin(LP[17] * t + LP[23])
        bx += LP[2] * d0
        by += LP[3] * d1
        tz = LP[4] * d2
    R = xmat
    tx = R[0] * bx + R[1] * by + R[2] * tz
    ty = R[3] * bx + R[4] * by + R[5] * tz
    tw = R[6] * bx + R[7] * by + R[8] * tz
    if LP[0] != 0.0 and LO[0] != 0.0:  # the force acts at the vehicle's CoM: add r x F
        rx = R[0] * LO[1] + R[1] * LO[2] + R[2] * LO[3]
        ry = R[3] * LO[1] + R[4] * LO[2] + R[5] * LO[3]
        rz = R[6] * LO[1] + R[7] * LO[2] + R[8] * LO[3]
        tx += ry * xfrc[2] - rz * xfrc[1]
        ty += rz * xfrc[0] - rx * xfrc[2]
        tw += rx * xfrc[1] - ry * xfrc[0]
    xfrc[3] = tx
    xfrc[4] = ty
    xfrc[5] = tw


@njit
def check_state(ST: np.ndarray, BOX: np.ndarray) -> int:
    """OK, NONFINITE_STATE or OUT_OF_BOX."""
    acc = 0.0
    for i in range(1, 20):
        acc += ST[i]
    if not math.isfinite(acc):
        return NONFINITE_STATE
    for i in range(3):
        if not (BOX[i] < ST[1 + i] < BOX[3 + i]):
            return OUT_OF_BOX
    return OK


@njit
def log_row(row: np.ndarray, ST: np.ndarray, ref: np.ndarray, wrench7: np.ndarray, ctrl: np.ndarray,
            mass: float) -> None:
    """One log row: t, pos, vel, pos_ref, vel_ref, att, att_ref, omega, wrench, thrust, mass."""
    row[0] = ST[0]
    for i in range(6):
        row[1 + i] = ST[1 + i]
        row[7 + i] = ref[i]
    for i in range(3):
        row[13 + i] = ST[7 + i]
        row[16 + i] = wrench7[4 + i]
        row[19 + i] = ST[13 + i]
    for i in range(4):
        row[22 + i] = wrench7[i]
    nu = ctrl.shape[0]
    for i in range(nu):
        row[26 + i] = ctrl[i]
    row[26 + nu] = mass


@njit
def closed_loop_step(tick: bool, t: float, qpos: np.ndarray, qvel: np.ndarray, xmat: np.ndarray,
                     xfrc: np.ndarray, ctrl: np.ndarray, SW: np.ndarray, refs: np.ndarray, ri: int,
                     cws: np.ndarray, n: int, logbuf: np.ndarray, li: int) -> int:
    """One physics step's work inside the control callback, for the built-in cascade.

    Loads every step; on a control tick: read the state, check it, run
    :func:`cascade_step` on reference row ``ri`` of refs (K, 12), mix into ctrl, and
    log into row ``li`` of logbuf (li < 0: no log). Returns OK or a divergence code.
    """
    nu = ctrl.shape[0]
    ST, LP, COM, BOX, FLAGS, P, lo, hi, scr = sim_views(SW, nu)
    apply_loads(t, qvel, xmat, LP, SW[56:60], xfrc)
    if not tick:
        return OK
    read_state(t, qpos, qvel, xmat, COM, ST)
    code = check_state(ST, BOX)
    if code != OK:
        return code
    ref = refs[ri]
    cascade_step(ST, ref, cws, n)
    OUT = workspace_views(cws, n)[9]
    ut, tx, ty, tz = OUT[O_UT], OUT[O_TX], OUT[O_TY], OUT[O_TZ]
    if not math.isfinite(ut + tx + ty + tz):
        return NONFINITE_OUTPUT
    FLAGS[0] = 1.0 if mix_kernel(P, lo, hi, ut, tx, ty, tz, ctrl, scr) else 0.0
    if li >= 0:
        log_row(logbuf[li], ST, ref, OUT, ctrl, LP[1])
    return OK


_ = (O_ROLLD, O_PITCHD, O_YAWD)  # the OUT layout log_row relies on: [ut, tx, ty, tz, roll_d, pitch_d, yaw_d]
