"""Compiled per-step kernels of the closed loop: state read-out, plant loads, logging.

Each is a plain function on flat float64 arrays with integer offsets (MjData arrays,
the simulation's workspace, the controller's workspace), compiled by
:func:`quad_mj.jit.njit`; no array views are made per call (numba reference-counts
each one). :func:`closed_loop_core` fuses them with the built-in controllers'
:func:`~quad_mj.controllers.cascade.cascade_step` and the mixer into the work of one
physics step for one vehicle; :func:`closed_loop_step` is its single-vehicle entry and
:func:`quad_mj.batch.batch_step` loops it over vehicles. The interpreted path of
:class:`~quad_mj.simulation.Simulation` (any other controller) calls the same pieces
one by one, so every path gives the same numbers.

Workspace ``SW`` layout (offsets from the vehicle's base ``so``): ST 0 (20,) state in
:class:`quad_mj.types.State` slot order; LP 20 (24,) loads [disturbance on, true mass
kg, Ix, Iy, Iz, gyro h = I_r Omega_r, amplitude (6), omega (6), phase (6)]; COM 44 (4,)
[offset on, CoM offset from the body frame origin (3) m, body frame]; BOX 48 (6,) [min
xyz, max xyz] m; FLAGS 54 (2,) [last mixer clip, spare]; LOFF 56 (4,) [on, the vehicle's
CoM relative to its free body's own CoM (3), body frame, m: where the disturbance force
must act]; MIX 60: the mixer (:mod:`quad_mj.mixer` layout, 8 nu).
"""

from __future__ import annotations

import math

import numpy as np

from quad_mj.controllers.cascade import O_TX, O_TY, O_TZ, O_UT, cascade_step, offsets
from quad_mj.jit import njit
from quad_mj.mixer import mix_kernel, mixer_size

__all__ = ["LOG_VECTORS", "LOG_FIXED", "LOG_PER_ACTUATOR", "row_width", "log_columns",
           "sim_size", "sim_views_py", "read_state", "apply_loads", "check_state", "log_row", "closed_loop_core",
           "closed_loop_step", "OK", "NONFINITE_STATE", "MUJOCO_WARNING", "OUT_OF_BOX", "NONFINITE_OUTPUT", "ST", "LP",
           "COM", "BOX",
           "FLAGS", "LOFF", "MIX", "claim_tick", "end_tick", "clocked_step", "new_clock", "reset_clock", "step_time",
           "NOT_PENDING", "NO_TICK"]

OK, NONFINITE_STATE, OUT_OF_BOX, NONFINITE_OUTPUT, MUJOCO_WARNING = 0, 1, 2, 3, 4
# the clock (int64 array): which callback call starts a physics step, which step is a control
# tick, which tick is logged, and whether the run has diverged (code and step)
C_CALLS, C_STEP, C_TICKS, C_NLOGGED, C_RI, C_SUB, C_LOGEVERY, C_NLOG, C_CPS, C_CODE, C_DIVSTEP = range(11)
NOT_PENDING, NO_TICK = -3, -2
ST, LP, COM, BOX, FLAGS, LOFF, MIX = 0, 20, 44, 48, 54, 56, 60


def sim_size(nu: int) -> int:
    """Length of the workspace for nu actuators."""
    return MIX + mixer_size(nu)


def sim_views_py(SW: np.ndarray, nu: int) -> dict[str, np.ndarray]:
    """The named views of one vehicle's workspace (Python side)."""
    return {"ST": SW[ST:LP], "LP": SW[LP:COM], "COM": SW[COM:BOX], "BOX": SW[BOX:FLAGS], "FLAGS": SW[FLAGS:LOFF],
            "LOFF": SW[LOFF:MIX], "MIX": SW[MIX : MIX + mixer_size(nu)]}


@njit
def read_state(t: float, qpos: np.ndarray, qa: int, qvel: np.ndarray, va: int, xmat: np.ndarray, xa: int,
               SW: np.ndarray, so: int) -> None:
    """Fill ST from the free joint's qpos[qa:qa+7], qvel[va:va+6] and the body's xmat[xa:xa+9].

    Position and velocity are the CoM's (world); Euler angles ZYX from the wxyz
    quaternion; Euler rates = W(roll, pitch) @ omega_body.
    """
    x, y, z = qpos[qa], qpos[qa + 1], qpos[qa + 2]
    qw, qx, qy, qz = qpos[qa + 3], qpos[qa + 4], qpos[qa + 5], qpos[qa + 6]
    vx, vy, vz = qvel[va], qvel[va + 1], qvel[va + 2]
    p, q, r = qvel[va + 3], qvel[va + 4], qvel[va + 5]
    c = so + COM
    if SW[c] != 0.0:
        R0, R1, R2, R3, R4, R5, R6, R7, R8 = (xmat[xa], xmat[xa + 1], xmat[xa + 2], xmat[xa + 3], xmat[xa + 4],
                                              xmat[xa + 5], xmat[xa + 6], xmat[xa + 7], xmat[xa + 8])
        ox, oy, oz = SW[c + 1], SW[c + 2], SW[c + 3]
        wx = R0 * p + R1 * q + R2 * r
        wy = R3 * p + R4 * q + R5 * r
        wz = R6 * p + R7 * q + R8 * r
        cx = R0 * ox + R1 * oy + R2 * oz
        cy = R3 * ox + R4 * oy + R5 * oz
        cz = R6 * ox + R7 * oy + R8 * oz
        x, y, z = x + cx, y + cy, z + cz
        vx, vy, vz = vx + wy * cz - wz * cy, vy + wz * cx - wx * cz, vz + wx * cy - wy * cx
    roll = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    sp = 2.0 * (qw * qy - qz * qx)
    pitch = math.asin(1.0 if sp > 1.0 else (-1.0 if sp < -1.0 else sp))
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    sr, cr = math.sin(roll), math.cos(roll)
    cp, tp = math.cos(pitch), math.tan(pitch)
    o = so + ST
    SW[o] = t
    SW[o + 1], SW[o + 2], SW[o + 3], SW[o + 4], SW[o + 5], SW[o + 6] = x, y, z, vx, vy, vz
    SW[o + 7], SW[o + 8], SW[o + 9] = roll, pitch, yaw
    SW[o + 10] = p + (sr * q + cr * r) * tp
    SW[o + 11] = cr * q - sr * r
    SW[o + 12] = (sr * q + cr * r) / cp
    SW[o + 13], SW[o + 14], SW[o + 15] = p, q, r
    SW[o + 16], SW[o + 17], SW[o + 18], SW[o + 19] = qw, qx, qy, qz


@njit
def apply_loads(t: float, qvel: np.ndarray, va: int, xmat: np.ndarray, xa: int, SW: np.ndarray, so: int,
                xfrc: np.ndarray, fa: int) -> None:
    """Write the paper's disturbances and the rotor gyroscopic torque into xfrc[fa:fa+6].

    Force m_true (d4, d5, d6) in the world frame at the vehicle's CoM (LOFF: its offset
    from the body's own CoM, where MuJoCo applies xfrc_applied); torque
    I (d1, d2, d3) - omega x (0, 0, I_r Omega_r) in the body frame, rotated to world.
    d_k = a_k sin(w_k t + p_k) (scale folded into a_k).
    """
    lp = so + LP
    h = SW[lp + 5]
    bx = -qvel[va + 4] * h
    by = qvel[va + 3] * h
    bz = 0.0
    on = SW[lp] != 0.0
    fx = fy = fz = 0.0
    if on:
        m = SW[lp + 1]
        d0 = SW[lp + 6] * math.sin(SW[lp + 12] * t + SW[lp + 18])
        d1 = SW[lp + 7] * math.sin(SW[lp + 13] * t + SW[lp + 19])
        d2 = SW[lp + 8] * math.sin(SW[lp + 14] * t + SW[lp + 20])
        fx = m * SW[lp + 9] * math.sin(SW[lp + 15] * t + SW[lp + 21])
        fy = m * SW[lp + 10] * math.sin(SW[lp + 16] * t + SW[lp + 22])
        fz = m * SW[lp + 11] * math.sin(SW[lp + 17] * t + SW[lp + 23])
        bx += SW[lp + 2] * d0
        by += SW[lp + 3] * d1
        bz = SW[lp + 4] * d2
    R0, R1, R2, R3, R4, R5, R6, R7, R8 = (xmat[xa], xmat[xa + 1], xmat[xa + 2], xmat[xa + 3], xmat[xa + 4],
                                          xmat[xa + 5], xmat[xa + 6], xmat[xa + 7], xmat[xa + 8])
    tx = R0 * bx + R1 * by + R2 * bz
    ty = R3 * bx + R4 * by + R5 * bz
    tw = R6 * bx + R7 * by + R8 * bz
    lo = so + LOFF
    if on and SW[lo] != 0.0:  # the force acts at the vehicle's CoM: add r x F
        rx = R0 * SW[lo + 1] + R1 * SW[lo + 2] + R2 * SW[lo + 3]
        ry = R3 * SW[lo + 1] + R4 * SW[lo + 2] + R5 * SW[lo + 3]
        rz = R6 * SW[lo + 1] + R7 * SW[lo + 2] + R8 * SW[lo + 3]
        tx += ry * fz - rz * fy
        ty += rz * fx - rx * fz
        tw += rx * fy - ry * fx
    if on:
        xfrc[fa], xfrc[fa + 1], xfrc[fa + 2] = fx, fy, fz
    xfrc[fa + 3] = tx
    xfrc[fa + 4] = ty
    xfrc[fa + 5] = tw


@njit
def check_state(SW: np.ndarray, so: int) -> int:
    """OK, NONFINITE_STATE or OUT_OF_BOX for the state in ST."""
    acc = 0.0
    for i in range(1, 20):
        acc += SW[so + i]
    if not math.isfinite(acc):
        return NONFINITE_STATE
    b = so + BOX
    for i in range(3):
        if not (SW[b + i] < SW[so + 1 + i] < SW[b + 3 + i]):
            return OUT_OF_BOX
    return OK


# the log's columns as log_row writes them: name -> width (thrust, the commanded ctrl, and
# thrust_applied, MjData.actuator_force, each n_actuators wide, go before mass); one
# definition, which the Simulation's named log fields are built from
LOG_VECTORS: tuple[tuple[str, int], ...] = (
    ("t", 1), ("pos", 3), ("vel", 3), ("pos_ref", 3), ("vel_ref", 3), ("att", 3), ("att_ref", 3),
    ("omega", 3), ("wrench", 4), ("mass", 1),
)
LOG_FIXED = sum(w for _, w in LOG_VECTORS)
"""Log columns besides the thrusts: a row is :func:`row_width` = LOG_FIXED + 2 nu wide."""
assert LOG_FIXED == 27  # the offsets in log_row below
LOG_PER_ACTUATOR: tuple[str, ...] = ("thrust", "thrust_applied")
"""The log's per-actuator fields, nu columns each, in row order (after wrench, before mass)."""


def row_width(nu: int) -> int:
    """Columns of one log row for nu actuators."""
    return LOG_FIXED + len(LOG_PER_ACTUATOR) * nu


def log_columns(nu: int) -> dict[str, slice]:
    """Each log field's columns in a row, for nu actuators."""
    cols: dict[str, slice] = {}
    c = 0
    for name, w in (*LOG_VECTORS[:-1], *((k, nu) for k in LOG_PER_ACTUATOR), LOG_VECTORS[-1]):
        cols[name] = slice(c, c + w)
        c += w
    return cols


@njit
def log_row(log: np.ndarray, lo: int, SW: np.ndarray, so: int, ref: np.ndarray, ro: int, w7: np.ndarray,
            wo: int, ctrl: np.ndarray, afrc: np.ndarray, ca: int, nu: int) -> None:
    """One log row at log[lo:]: t, pos, vel, pos_ref, vel_ref, att, att_ref, omega, wrench, thrust,
    thrust_applied, mass.

    w7[wo:wo+7]: [U_t, tau_x, tau_y, tau_z, roll_d, pitch_d, yaw_d] (a controller's OUT).
    ctrl[ca:ca+nu]: the commands just mixed (thrust); afrc[ca:ca+nu]: MjData.actuator_force
    as the control callback finds it, i.e. the force MuJoCo applied over the physics step
    that ended at t (thrust_applied; it lags ctrl by that step, and by the motor's filter).
    """
    log[lo] = SW[so]
    for i in range(6):
        log[lo + 1 + i] = SW[so + 1 + i]
        log[lo + 7 + i] = ref[ro + i]
    for i in range(3):
        log[lo + 13 + i] = SW[so + 7 + i]
        log[lo + 16 + i] = w7[wo + 4 + i]
        log[lo + 19 + i] = SW[so + 13 + i]
    for i in range(4):
        log[lo + 22 + i] = w7[wo + i]
    for i in range(nu):
        log[lo + 26 + i] = ctrl[ca + i]
        log[lo + 26 + nu + i] = afrc[ca + i]
    log[lo + 26 + 2 * nu] = SW[so + LP + 1]


@njit
def closed_loop_core(tick: bool, t: float, qpos: np.ndarray, qa: int, qvel: np.ndarray, va: int,
                     xmat: np.ndarray, xa: int, xfrc: np.ndarray, fa: int, ctrl: np.ndarray, afrc: np.ndarray,
                     ca: int, nu: int, SW: np.ndarray, so: int, refs: np.ndarray, ro: int, cws: np.ndarray,
                     co: int, n: int, log: np.ndarray, lo: int) -> int:
    """One physics step's work for one vehicle, for the built-in cascade (flat arrays + offsets).

    Loads every step; on a control tick: read the state, check it, run
    :func:`cascade_step` on the reference refs[ro:ro+12], mix into ctrl[ca:ca+nu], and log
    at log[lo:] (lo < 0: no log). Returns OK or a divergence code.
    """
    apply_loads(t, qvel, va, xmat, xa, SW, so, xfrc, fa)
    if not tick:
        return OK
    read_state(t, qpos, qa, qvel, va, xmat, xa, SW, so)
    code = check_state(SW, so)
    if code != OK:
        return code
    cascade_step(SW, so, refs, ro, cws, co, n)
    out = co + offsets(n)[8]
    ut, tx, ty, tz = cws[out + O_UT], cws[out + O_TX], cws[out + O_TY], cws[out + O_TZ]
    if not math.isfinite(ut + tx + ty + tz):
        return NONFINITE_OUTPUT
    SW[so + FLAGS] = 1.0 if mix_kernel(SW, so + MIX, nu, ut, tx, ty, tz, ctrl, ca) else 0.0
    if lo >= 0:
        log_row(log, lo, SW, so, refs, ro, cws, out, ctrl, afrc, ca, nu)
    return OK


@njit
def closed_loop_step(tick: bool, t: float, qpos: np.ndarray, qvel: np.ndarray, xmat: np.ndarray,
                     xfrc: np.ndarray, ctrl: np.ndarray, afrc: np.ndarray, arena: np.ndarray, co: int, n: int,
                     refs: np.ndarray, ri: int, lo0: int, li: int) -> int:
    """:func:`closed_loop_core` for one vehicle whose MjData arrays are its own views.

    qpos (7,), qvel (6,), xmat (9,), xfrc (6,), ctrl (nu,), afrc (nu,) actuator_force: the
    vehicle's MjData views;
    arena: [sim workspace at 0 | controller workspace at co (n centres) | log at lo0,
    rows of LOG_FIXED + 2 nu]; refs: flat (K*12,) references of the chunk, row ri; li: log row
    (< 0: no log).
    """
    nu = ctrl.shape[0]
    lo = lo0 + li * (LOG_FIXED + 2 * nu) if li >= 0 else -1  # row_width(nu)
    return closed_loop_core(tick, t, qpos, 0, qvel, 0, xmat, 0, xfrc, 0, ctrl, afrc, 0, nu, arena, 0, refs, ri * 12,
                            arena, co, n, arena, lo)


def new_clock(substeps: int, log_every: int, n_log: int, calls_per_step: int) -> np.ndarray:
    """A fresh clock. calls_per_step: MuJoCo's control-callback calls per mj_step (4 for RK4,
    else 1), so that stretches without events can run as one ``mj_step(m, d, nstep)``."""
    c = np.zeros(11, dtype=np.int64)
    c[C_SUB], c[C_LOGEVERY], c[C_NLOG], c[C_CPS] = substeps, log_every, n_log, calls_per_step
    return c


def reset_clock(clock: np.ndarray) -> None:
    """Back to step 0, nothing logged, not diverged (the configuration entries are kept)."""
    clock[[C_CALLS, C_STEP, C_TICKS, C_NLOGGED, C_RI, C_CODE, C_DIVSTEP]] = 0


@njit
def step_time(clock: np.ndarray, dt: float) -> float:
    """The time of the physics step the next claim_tick call belongs to, s: ``step * dt``.

    Every runner uses it (not MuJoCo's ``d.time``, a running sum of timesteps), so the
    controller, the loads and the log see exactly the same times on every path."""
    return clock[C_STEP] * dt


@njit
def claim_tick(clock: np.ndarray) -> int:
    """The bookkeeping of one control-callback call (every runner uses this one).

    Returns NOT_PENDING for a call that is not the first of its physics step (RK4's later
    stages) or after a divergence (control held), NO_TICK for a physics step without
    control, else the log row of this control tick (-1: none).
    """
    if clock[C_CODE] != 0:
        return NOT_PENDING
    c = clock[C_CALLS]
    clock[C_CALLS] = c + 1
    if c % clock[C_CPS] != 0:
        return NOT_PENDING
    k = clock[C_STEP]
    clock[C_STEP] = k + 1
    if k % clock[C_SUB] != 0:
        return NO_TICK
    j = clock[C_TICKS]
    clock[C_TICKS] = j + 1
    if j % clock[C_LOGEVERY] == 0 and clock[C_NLOGGED] < clock[C_NLOG]:
        return clock[C_NLOGGED]
    return -1


@njit
def end_tick(clock: np.ndarray, li: int, code: int) -> None:
    """After a control tick's work: the next reference row, the log row kept if it was
    written, and a divergence recorded (code and step) so that later calls hold control."""
    clock[C_RI] += 1
    if code == OK:
        if li >= 0:
            clock[C_NLOGGED] = li + 1
    elif clock[C_CODE] == 0:
        clock[C_CODE] = code
        clock[C_DIVSTEP] = clock[C_STEP] - 1


@njit
def clocked_step(qpos: np.ndarray, qvel: np.ndarray, xmat: np.ndarray, xfrc: np.ndarray, ctrl: np.ndarray,
                 afrc: np.ndarray, arena: np.ndarray, co: int, n: int, refs: np.ndarray, lo0: int, clock: np.ndarray,
                 dt: float) -> None:
    """:func:`claim_tick`, :func:`closed_loop_step` and :func:`end_tick`: the whole control
    callback of the lean path in one compiled call. The step's time is ``step * dt`` (see
    :func:`step_time`). On a divergence ctrl is zeroed and the time kept in FLAGS[1]."""
    t = step_time(clock, dt)
    li = claim_tick(clock)
    if li == NOT_PENDING:
        return
    tick = li != NO_TICK
    code = closed_loop_step(tick, t, qpos, qvel, xmat, xfrc, ctrl, afrc, arena, co, n, refs, clock[C_RI], lo0,
                            li if tick else -1)
    if tick:
        end_tick(clock, li, code)
        if code != OK:
            for i in range(ctrl.shape[0]):
                ctrl[i] = 0.0
            arena[FLAGS + 1] = t
