"""The lane: one vehicle's compiled per-step work, and the workspaces it runs on.

A *lane* is one vehicle of a :class:`quad_mj.sim.runner.Runner`. Its numbers live in three
declared workspaces (:mod:`quad_mj.workspace`), so no kernel holds a literal offset:

* :data:`PLANT` (float64, in the runner's arena): the state the controller sees, the plant
  loads (the paper's disturbances, the true mass and inertia, the rotor gyroscopic term),
  the CoM offsets, the divergence bounds (the world box, the distance from the reference), flags
  and the mixer;
* :data:`LANE` (int64, one row of the runner's lane table): where the lane's vehicle is in
  MjData (qpos/qvel addresses, body, first actuator), where its workspaces, controller
  output, log and chunk inputs are in the arena, which compiled controller it runs, and
  its divergence record;
* :data:`CLOCK` (int64, the runner's): which callback call starts a physics step, which
  step is a control tick, which tick is logged, and whether every lane has stopped.

The kernels here are the pieces of one physics step for one lane (the loads, the state
read-out and its check, the log row, the divergence); :mod:`quad_mj.sim.step` composes them,
with the effects of :mod:`quad_mj.sim.effects` and the controllers' compiled ticks, over all
lanes into the runner's one compiled step; Python controllers run between its two halves.
"""

from __future__ import annotations

import math

import numpy as np

from quad_mj.jit import njit
from quad_mj.logspec import (
    L_ATT,
    L_ATT_REF,
    L_MASS_AFTER_WRENCH,
    L_OMEGA,
    L_POS,
    L_POS_REF,
    L_T,
    L_THRUST,
    L_VEL,
    L_VEL_REF,
    L_WRENCH_NU,
    log_columns,
    row_width,
)
from quad_mj.types import (
    R_X,
    REF,
    S_DPITCH,
    S_DROLL,
    S_DYAW,
    S_P,
    S_PITCH,
    S_Q,
    S_QW,
    S_QX,
    S_QY,
    S_QZ,
    S_R,
    S_ROLL,
    S_T,
    S_VX,
    S_VY,
    S_VZ,
    S_X,
    S_Y,
    S_YAW,
    S_Z,
    STATE,
)
from quad_mj.vehicle.mixer import mixer_size
from quad_mj.workspace import Field, Workspace

__all__ = ["PLANT", "LANE", "CLOCK", "OUT", "plant_layout", "row_width", "log_columns", "read_state", "apply_loads",
           "check_state", "log_row", "lane_diverge", "OK", "NONFINITE_STATE",
           "MUJOCO_WARNING", "OUT_OF_BOX", "OFF_TRACK", "NONFINITE_OUTPUT", "claim_tick", "end_tick", "new_clock",
           "reset_clock", "step_time", "NOT_PENDING", "NO_TICK"]

OK, NONFINITE_STATE, OUT_OF_BOX, NONFINITE_OUTPUT, MUJOCO_WARNING, OFF_TRACK = 0, 1, 2, 3, 4, 5

PLANT = Workspace("plant", [
    Field("state", (STATE.size,), "SI", "the state the controller sees (quad_mj.types.STATE order)"),
    Field("dist_on", (1,), "-", "1: the paper's disturbances d1..d6 act"),
    Field("mass", (1,), "kg", "the plant's true mass (the vehicle's subtree)"),
    Field("inertia", (3,), "kg m^2", "the plant's true principal inertia Ix, Iy, Iz"),
    Field("gyro_h", (1,), "N m s", "rotor angular momentum I_r Omega_r of the gyroscopic torque (0: off)"),
    Field("dist_amp", (6,), "m/s^2, rad/s^2", "amplitudes of d1..d6 (scale folded in)"),
    Field("dist_omega", (6,), "rad/s", "angular frequencies of d1..d6"),
    Field("dist_phase", (6,), "rad", "phases of d1..d6"),
    Field("com_on", (1,), "-", "1: the vehicle's CoM is offset from its body frame origin"),
    Field("com", (3,), "m", "CoM offset from the body frame origin, body frame"),
    Field("box_min", (3,), "m", "the allowed box's lower corner, world"),
    Field("box_max", (3,), "m", "the allowed box's upper corner, world"),
    Field("div_err2", (1,), "m^2", "the square of the largest distance from the reference (verdict.diverge_error)"),
    Field("clipped", (1,), "-", "1: the last mix clipped"),
    Field("div_t", (1,), "s", "time of the lane's divergence"),
    Field("loff_on", (1,), "-", "1: the vehicle's CoM is not its free body's own CoM"),
    Field("loff", (3,), "m", "the vehicle's CoM relative to its free body's CoM, body frame (where forces act)"),
    Field("mixer", ("mix",), "-", "the mixer (quad_mj.vehicle.mixer layout)"),
])
"""A lane's float64 workspace in the runner's arena (``mix`` = mixer_size(nu))."""
PL = PLANT.index()
"""PLANT's offsets by field name (:meth:`~quad_mj.workspace.Workspace.index`)."""


def plant_layout(nu: int):  # noqa: ANN201  (a workspace.Layout)
    """:data:`PLANT` laid out for nu actuators."""
    return PLANT.layout(mix=mixer_size(nu))


LANE = Workspace("lane", [
    Field("qpos_adr", doc="the free joint's first qpos"), Field("qvel_adr", doc="its first dof"),
    Field("body", doc="the vehicle's free body id"), Field("act_adr", doc="its first actuator"),
    Field("nu", doc="its number of actuators"),
    Field("plant", doc="the PLANT workspace's offset in the arena"),
    Field("ctrl", doc="the controller workspace's offset in the arena"),
    Field("out", doc="the controller's outputs (OUT) offset in the arena"),
    Field("kind", doc="compiled controller kind (quad_mj.sim.step dispatch), -1: Python update"),
    Field("log", doc="the log's offset in the arena"), Field("ncol", doc="log row width"),
    Field("ref", doc="the chunk's reference rows' offset in X"),
    Field("code", doc="0: flying, else the divergence code"),
    Field("div_row", doc="log rows kept at the divergence"),
    Field("park", doc="1: a diverged vehicle is parked far below (other lanes share its MjData)"),
    Field("effects", doc="the effects block's offset in the arena (quad_mj.sim.effects), -1: no effect on"),
    Field("wind", doc="the chunk's air-velocity rows' offset in X (3 per physics step)"),
    Field("noise", doc="the chunk's sensor normals' offset in X (15 per control tick)"),
    Field("metrics", doc="the metrics block's offset in the arena (quad_mj.sim.reduce), -1: none"),
    Field("folded", doc="log rows of the buffer folded into the metrics (-1: stopped, all folded)"),
], dtype=np.int64)
"""One row of the runner's int64 lane table."""
LN = LANE.index()
"""LANE's offsets by field name (:meth:`~quad_mj.workspace.Workspace.index`)."""

OUT = Workspace("out", [
    Field("wrench", (4,), "N, N m", "[U_t, tau_x, tau_y, tau_z]: thrust along body z, body-frame torques"),
    Field("att_ref", (3,), "rad", "the attitude reference to log (roll_d, pitch_d, yaw_d)"),
    Field("saturated", (1,), "-", "1: a limit acted this tick"),
])
"""What every controller tick writes (a field ``out`` of its workspace)."""
OU = OUT.index()
"""OUT's offsets by field name."""

CLOCK = Workspace("clock", [
    Field("calls", doc="control-callback calls so far"), Field("step", doc="physics steps started"),
    Field("ticks", doc="control ticks so far"), Field("n_logged", doc="log rows written"),
    Field("ri", doc="reference row of the next tick in the chunk"), Field("substeps", doc="physics steps per tick"),
    Field("log_every", doc="ticks per logged row"), Field("n_log", doc="log rows available"),
    Field("calls_per_step", doc="callback calls per mj_step (4 for RK4)"),
    Field("code", doc="0, or the code that stopped every lane (control held)"),
    Field("div_step", doc="the physics step at which the last lane stopped"),
    Field("chunk0", doc="the first physics step of the chunk (row 0 of its inputs)"),
    Field("fold_at", doc="a streaming runner: the stretch's last physics step (metrics folded), else -1"),
], dtype=np.int64)
"""The runner's int64 clock."""
CK = CLOCK.index()
"""CLOCK's offsets by field name (:meth:`~quad_mj.workspace.Workspace.index`)."""
NOT_PENDING, NO_TICK = -3, -2
N_STATE = STATE.size
REF_W = REF.size
"""Floats per reference row in the chunk inputs X (quad_mj.types.REF)."""


@njit(inline=True)
def com_shift(x: float, y: float, z: float, vx: float, vy: float, vz: float, p: float, q: float, r: float,
              R0: float, R1: float, R2: float, R3: float, R4: float, R5: float, R6: float, R7: float, R8: float,
              ox: float, oy: float, oz: float) -> tuple[float, float, float, float, float, float]:
    """The CoM's position and velocity (world, m and m/s) from the body frame origin's, its
    rotation R (row-major, body -> world), body rates p, q, r (rad/s) and the CoM offset o (m,
    body frame)."""
    wx = R0 * p + R1 * q + R2 * r
    wy = R3 * p + R4 * q + R5 * r
    wz = R6 * p + R7 * q + R8 * r
    cx = R0 * ox + R1 * oy + R2 * oz
    cy = R3 * ox + R4 * oy + R5 * oz
    cz = R6 * ox + R7 * oy + R8 * oz
    return x + cx, y + cy, z + cz, vx + wy * cz - wz * cy, vy + wz * cx - wx * cz, vz + wx * cy - wy * cx


@njit(inline=True)
def write_state(st: np.ndarray, o: int, t: float, x: float, y: float, z: float, vx: float, vy: float, vz: float,
                qw: float, qx: float, qy: float, qz: float, p: float, q: float, r: float) -> None:
    """The state in :data:`quad_mj.types.STATE` slot order into st[o:o+20]: ZYX Euler angles from
    the wxyz quaternion, Euler rates = W(roll, pitch) @ omega_body. The one read-out of the
    simulation's lanes and of the Gymnasium envs."""
    roll = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    sp = 2.0 * (qw * qy - qz * qx)
    pitch = math.asin(1.0 if sp > 1.0 else (-1.0 if sp < -1.0 else sp))
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    sr, cr = math.sin(roll), math.cos(roll)
    cp, tp = math.cos(pitch), math.tan(pitch)
    st[o + S_T] = t
    st[o + S_X], st[o + S_Y], st[o + S_Z], st[o + S_VX], st[o + S_VY], st[o + S_VZ] = x, y, z, vx, vy, vz
    st[o + S_ROLL], st[o + S_PITCH], st[o + S_YAW] = roll, pitch, yaw
    st[o + S_DROLL] = p + (sr * q + cr * r) * tp
    st[o + S_DPITCH] = cr * q - sr * r
    st[o + S_DYAW] = (sr * q + cr * r) / cp
    st[o + S_P], st[o + S_Q], st[o + S_R] = p, q, r
    st[o + S_QW], st[o + S_QX], st[o + S_QY], st[o + S_QZ] = qw, qx, qy, qz


@njit(inline=True)
def read_state(t: float, qpos: np.ndarray, qa: int, qvel: np.ndarray, va: int, xmat: np.ndarray, xa: int,
               W: np.ndarray, so: int) -> None:
    """Fill the lane's ``state`` (W[so + PL.state:]) from the free joint's qpos[qa:qa+7],
    qvel[va:va+6] and the body's xmat[xa:xa+9] (:func:`write_state`).

    Position and velocity are the CoM's (world; :func:`com_shift` when the CoM is offset).
    """
    x, y, z = qpos[qa], qpos[qa + 1], qpos[qa + 2]
    qw, qx, qy, qz = qpos[qa + 3], qpos[qa + 4], qpos[qa + 5], qpos[qa + 6]
    vx, vy, vz = qvel[va], qvel[va + 1], qvel[va + 2]
    p, q, r = qvel[va + 3], qvel[va + 4], qvel[va + 5]
    if W[so + PL.com_on] != 0.0:
        c = so + PL.com
        x, y, z, vx, vy, vz = com_shift(x, y, z, vx, vy, vz, p, q, r, xmat[xa], xmat[xa + 1], xmat[xa + 2],
                                        xmat[xa + 3], xmat[xa + 4], xmat[xa + 5], xmat[xa + 6], xmat[xa + 7],
                                        xmat[xa + 8], W[c], W[c + 1], W[c + 2])
    write_state(W, so + PL.state, t, x, y, z, vx, vy, vz, qw, qx, qy, qz, p, q, r)


@njit(inline=True)
def apply_loads(t: float, qvel: np.ndarray, va: int, xmat: np.ndarray, xa: int, W: np.ndarray, so: int,
                xfrc: np.ndarray, fa: int) -> None:
    """Write the paper's disturbances and the rotor gyroscopic torque into xfrc[fa:fa+6].

    Force m_true (d4, d5, d6) in the world frame at the vehicle's CoM (``loff``: its offset
    from the body's own CoM, where MuJoCo applies xfrc_applied); torque
    I (d1, d2, d3) - omega x (0, 0, I_r Omega_r) in the body frame, rotated to world.
    d_k = a_k sin(w_k t + p_k) (scale folded into a_k).
    """
    h = W[so + PL.gyro_h]
    bx = -qvel[va + 4] * h
    by = qvel[va + 3] * h
    bz = 0.0
    on = W[so + PL.dist_on] != 0.0
    fx = fy = fz = 0.0
    if on:
        m = W[so + PL.mass]
        a, w, ph, ii = so + PL.dist_amp, so + PL.dist_omega, so + PL.dist_phase, so + PL.inertia
        d0 = W[a] * math.sin(W[w] * t + W[ph])
        d1 = W[a + 1] * math.sin(W[w + 1] * t + W[ph + 1])
        d2 = W[a + 2] * math.sin(W[w + 2] * t + W[ph + 2])
        fx = m * W[a + 3] * math.sin(W[w + 3] * t + W[ph + 3])
        fy = m * W[a + 4] * math.sin(W[w + 4] * t + W[ph + 4])
        fz = m * W[a + 5] * math.sin(W[w + 5] * t + W[ph + 5])
        bx += W[ii] * d0
        by += W[ii + 1] * d1
        bz = W[ii + 2] * d2
    R0, R1, R2, R3, R4, R5, R6, R7, R8 = (xmat[xa], xmat[xa + 1], xmat[xa + 2], xmat[xa + 3], xmat[xa + 4],
                                          xmat[xa + 5], xmat[xa + 6], xmat[xa + 7], xmat[xa + 8])
    tx = R0 * bx + R1 * by + R2 * bz
    ty = R3 * bx + R4 * by + R5 * bz
    tw = R6 * bx + R7 * by + R8 * bz
    if on and W[so + PL.loff_on] != 0.0:  # the force acts at the vehicle's CoM: add r x F
        lx, ly, lz = W[so + PL.loff], W[so + PL.loff + 1], W[so + PL.loff + 2]
        rx = R0 * lx + R1 * ly + R2 * lz
        ry = R3 * lx + R4 * ly + R5 * lz
        rz = R6 * lx + R7 * ly + R8 * lz
        tx += ry * fz - rz * fy
        ty += rz * fx - rx * fz
        tw += rx * fy - ry * fx
    if on:
        xfrc[fa], xfrc[fa + 1], xfrc[fa + 2] = fx, fy, fz
    xfrc[fa + 3] = tx
    xfrc[fa + 4] = ty
    xfrc[fa + 5] = tw


@njit(inline=True)
def check_state(W: np.ndarray, so: int, X: np.ndarray, ro: int) -> int:
    """OK, NONFINITE_STATE, OUT_OF_BOX (outside the world box) or OFF_TRACK (farther than
    ``div_err2``'s root from the reference position X[ro + R_X:], m) for the lane's state."""
    o = so + PL.state
    acc = 0.0
    for i in range(S_X, N_STATE):
        acc += W[o + i]
    if not math.isfinite(acc):
        return NONFINITE_STATE
    for i in range(3):
        if not (W[so + PL.box_min + i] < W[o + S_X + i] < W[so + PL.box_max + i]):
            return OUT_OF_BOX
    e2 = 0.0
    for i in range(3):
        d = W[o + S_X + i] - X[ro + R_X + i]
        e2 += d * d
    if e2 > W[so + PL.div_err2]:
        return OFF_TRACK
    return OK


@njit(inline=True)
def log_row(W: np.ndarray, lo: int, so: int, X: np.ndarray, ro: int, out: int, ctrl: np.ndarray,
            afrc: np.ndarray, ca: int, nu: int) -> None:
    """One log row (:data:`quad_mj.logspec.LOG`) at W[lo:] from the lane's state (W[so:]), the
    reference X[ro:ro+12] and the controller's outputs W[out:out+8] (:data:`OUT`).

    ctrl[ca:ca+nu]: the commands just mixed (thrust); afrc[ca:ca+nu]: MjData.actuator_force
    as the control callback finds it, i.e. the force MuJoCo applied over the physics step
    that ended at t (thrust_applied; it lags ctrl by that step, and by the motor's filter).
    """
    st = so + PL.state
    W[lo + L_T] = W[st + S_T]
    for i in range(3):
        W[lo + L_POS + i] = W[st + S_X + i]
        W[lo + L_VEL + i] = W[st + S_VX + i]
        W[lo + L_POS_REF + i] = X[ro + R_X + i]
        W[lo + L_VEL_REF + i] = X[ro + R_X + 3 + i]
        W[lo + L_ATT + i] = W[st + S_ROLL + i]
        W[lo + L_ATT_REF + i] = W[out + OU.att_ref + i]
        W[lo + L_OMEGA + i] = W[st + S_P + i]
    for i in range(nu):
        W[lo + L_THRUST + i] = ctrl[ca + i]
        W[lo + L_THRUST + nu + i] = afrc[ca + i]
    lw = lo + L_THRUST + L_WRENCH_NU * nu  # the wrench, then the mass, after the per-actuator fields
    for i in range(4):
        W[lw + i] = W[out + OU.wrench + i]
    W[lw + L_MASS_AFTER_WRENCH] = W[so + PL.mass]


@njit
def lane_diverge(v: int, code: int, t: float, li: int, qpos: np.ndarray, qvel: np.ndarray, ctrl: np.ndarray,
                 lanes: np.ndarray, W: np.ndarray, clock: np.ndarray) -> None:
    """Stop lane v: record the code, the log rows it keeps and the time; zero its commands; park a
    vehicle that shares its MjData with others (a NaN would make MuJoCo reset every vehicle)."""
    lanes[v, LN.code] = code
    lanes[v, LN.div_row] = li if li >= 0 else clock[CK.n_logged]
    W[lanes[v, LN.plant] + PL.div_t] = t
    ca = lanes[v, LN.act_adr]
    for i in range(lanes[v, LN.nu]):
        ctrl[ca + i] = 0.0
    if lanes[v, LN.park] != 0 and code == NONFINITE_STATE:
        qa, va = lanes[v, LN.qpos_adr], lanes[v, LN.qvel_adr]
        for i in range(7):
            qpos[qa + i] = 0.0
        qpos[qa + 3] = 1.0
        qpos[qa + 2] = -1e3 - 10.0 * v
        for i in range(6):
            qvel[va + i] = 0.0


def new_clock(substeps: int, log_every: int, n_log: int, calls_per_step: int) -> np.ndarray:
    """A fresh clock. calls_per_step: MuJoCo's control-callback calls per mj_step (4 for RK4,
    else 1), so that stretches without events can run as one ``mj_step(m, d, nstep)``."""
    c = np.zeros(CLOCK.size, dtype=np.int64)
    c[CK.substeps], c[CK.log_every], c[CK.n_log], c[CK.calls_per_step] = substeps, log_every, n_log, calls_per_step
    c[CK.fold_at] = -1
    return c


def reset_clock(clock: np.ndarray) -> None:
    """Back to step 0, nothing logged, not stopped (the configuration entries are kept)."""
    clock[[CK.calls, CK.step, CK.ticks, CK.n_logged, CK.ri, CK.code, CK.div_step]] = 0


@njit(inline=True)
def step_time(clock: np.ndarray, dt: float) -> float:
    """The time of the physics step the next claim_tick call belongs to, s: ``step * dt``.

    The runner uses it (not MuJoCo's ``d.time``, a running sum of timesteps), so the
    controller, the loads and the log see exactly the same times on every path."""
    return clock[CK.step] * dt


@njit(inline=True)
def claim_tick(clock: np.ndarray) -> int:
    """The bookkeeping of one control-callback call.

    Returns NOT_PENDING for a call that is not the first of its physics step (RK4's later
    stages) or once every lane has stopped (control held), NO_TICK for a physics step
    without control, else the log row of this control tick (-1: none).
    """
    if clock[CK.code] != 0:
        return NOT_PENDING
    c = clock[CK.calls]
    clock[CK.calls] = c + 1
    if c % clock[CK.calls_per_step] != 0:
        return NOT_PENDING
    k = clock[CK.step]
    clock[CK.step] = k + 1
    if k % clock[CK.substeps] != 0:
        return NO_TICK
    j = clock[CK.ticks]
    clock[CK.ticks] = j + 1
    if j % clock[CK.log_every] == 0 and clock[CK.n_logged] < clock[CK.n_log]:
        return clock[CK.n_logged]
    return -1


@njit(inline=True)
def end_tick(clock: np.ndarray, li: int, alive: int, code: int) -> None:
    """After a control tick's work on every lane: the next reference row, the log row kept if
    it was written (by any lane still flying), and, when no lane flies any more, the code
    and step at which the run stopped (later calls then hold control)."""
    clock[CK.ri] += 1
    if alive > 0:
        if li >= 0:
            clock[CK.n_logged] = li + 1
    elif clock[CK.code] == 0:
        clock[CK.code] = code
        clock[CK.div_step] = clock[CK.step] - 1
