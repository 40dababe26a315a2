"""The cascaded PID most flight stacks use (``controller.name: pid``), a standard baseline.

Reference: PX4 Autopilot's multicopter controllers (github.com/PX4/PX4-Autopilot, BSD-3):
``mc_pos_control/PositionControl`` (position P -> velocity PID -> thrust vector),
``mc_att_control/AttitudeControl`` (quaternion attitude P with yaw de-prioritised) and
``lib/rate_control`` (body-rate PID); the structure is also D. Brescianini, M. Hehn,
R. D'Andrea, "Nonlinear quadrocopter attitude control", ETH Zurich tech. report, 2013.
quad-mj writes it z up (PX4 is NED) and in acceleration units: every gain multiplies an
error to give m/s^2 or rad/s^2, the nominal mass m and inertia J scale the result, so one
set of gains flies every airframe. Loops, outer to inner (all per axis unless noted)::

    v_sp  = v_d + K_p (x_d - x)                                    position P
    e_v   = v_sp - v
    a     = a_d + K_v e_v + I_v - K_vd v'                           velocity PID (+ reference accel)
    T     = (a_x, a_y, a_z + g), limited (below), U_t = m |T|        thrust vector
    R_sp  = PX4 bodyzToAttitude(T / |T|, psi_d)                    desired attitude
    w_sp  = K_att 2 vec(q^-1 q_d')  +  psi_d' R^T e3, |w_sp_i| <= w_max_i   attitude P
    e_w   = w_sp - w
    tau   = J (K_w e_w + I_w - K_wd w')                             body-rate PID

``q_d'`` is PX4's desired attitude with its yaw error scaled by ``yaw_weight`` (roll and
pitch first; the yaw gain is divided by the weight so small yaw errors see K_att_z); the
quaternion error needs no angle wrapping (a yaw error of 350 deg is -10 deg). v' and w' are
first-order low-passed differences of the measured velocity and body rates (cut-offs
``vel_d_cutoff_hz``, ``rate_d_cutoff_hz``). T's direction uses the full vector (the same
inversion as the paper's cascade, Eq 2.5 corrected) where PX4 assumes g for the direction.

Limits, shared with the paper's cascade (``controller.limits``,
:class:`~quad_mj.controllers.cascade.LimitsCfg`): ``T_z >= min_vertical_accel g``, tilt
``|T_xy| <= tan(max_tilt) T_z``, then PX4's vertical priority under the thrust cap
``m |T| <= max_thrust_frac`` of the airframe's maximum (``T_z`` first, ``T_xy`` what is
left). Anti-windup, as PX4: the z velocity integrator stops while the thrust is at a limit
and the error pushes further into it; x, y use tracking anti-windup
``e_v,xy -= (2 / K_v,x) (a_xy - T_xy)`` (Rundqwist 1990) when the produced horizontal
acceleration is the smaller; ``|I_v| <= vel_i_limit``. The rate integrator gets PX4's
``i_factor = max(0, 1 - (e_w / 400 deg/s)^2)`` and ``|I_w| <= rate_i_limit``.

Default gains: PX4's attitude defaults (MC_ROLL_P = MC_PITCH_P = 6.5, MC_YAW_P = 2.8,
MC_YAW_WEIGHT = 0.4, rate limits 220/220/200 deg/s); rate loop P = 4 K_att (in
acceleration units, attitude-rate pair critically damped: omega_n = 2 K_att = 13 rad/s
roll/pitch, 5.6 yaw, without I and D), rate I and D in PX4's default ratios to P; position
and velocity designed for omega_n = sqrt(K_p K_v) = 3.2 rad/s, zeta = K_v / (2 omega_n)
= 0.79 (x, y: K_p = 2, K_v = 5) and 3.5 rad/s, 0.87 (z: K_p = 2, K_v = 6), faster than
PX4's defaults (MPC_XY_P 0.95, MPC_XY_VEL_P_ACC 1.8: 1.3 rad/s), comparable with the
paper's position loop; velocity I 1 / 1 / 10 1/s^2 (z fast enough to integrate the 30 % mass
drop's 4.2 m/s^2 away in about 2 s), velocity D 0.1 / 0.1 / 0 (PX4: 0.2 / 0.2 / 0).

The tick is the compiled kernel :func:`pid_step` on the controller's flat workspace
(offsets below); :class:`PID` owns the workspace and fills it once from the config.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from quad_mj.cfgbase import MAX_GAIN, check
from quad_mj.controllers.base import CompiledController, register
from quad_mj.controllers.cascade import fill_model_and_limits
from quad_mj.jit import njit
from quad_mj.types import R_AX, R_VX, R_X, R_YAW, R_YAW_RATE, S_P, S_QW, S_QX, S_QY, S_QZ, S_VX, S_X
from quad_mj.workspace import Field, Workspace

if TYPE_CHECKING:
    from quad_mj.config import ControllerCfg
    from quad_mj.vehicle.airframe import Airframe

__all__ = ["PID", "PIDParams", "pid_step", "attitude_rate_setpoint", "WS_SIZE"]

PID_WS = Workspace("pid", [
    Field("pos_p", (3,), "1/s", "position P, world x y z"), Field("vel_p", (3,), "1/s", "velocity P"),
    Field("vel_i", (3,), "1/s^2", "velocity I"), Field("vel_d", (3,), "-", "velocity D"),
    Field("att_p", (3,), "1/s", "attitude P (yaw divided by the yaw weight)"),
    Field("rate_p", (3,), "1/s", "body-rate P"), Field("rate_i", (3,), "1/s^2", "body-rate I"),
    Field("rate_d", (3,), "-", "body-rate D"), Field("rate_max", (3,), "rad/s", "body-rate setpoint limits"),
    Field("rate_i_limit", (3,), "rad/s^2", "rate integrator bounds"),
    Field("mass", (1,), "kg", "nominal mass"), Field("g", (1,), "m/s^2", "gravity"),
    Field("inertia", (3, 3), "kg m^2", "nominal inertia about the CoM, body frame"),
    Field("tan_tilt", (1,), "-", "tan of the tilt limit"), Field("min_az", (1,), "m/s^2", "lowest T_z"),
    Field("max_ut", (1,), "N", "thrust cap"), Field("vel_i_limit", (1,), "m/s^2", "velocity integrator bound"),
    Field("yaw_weight", (1,), "-", "PX4 MC_YAW_WEIGHT"), Field("dt", (1,), "s", "control period"),
    Field("alpha_v", (1,), "-", "velocity-derivative low-pass coefficient"),
    Field("alpha_r", (1,), "-", "rate-derivative low-pass coefficient"),
    Field("vel_int", (3,), "m/s^2", "velocity integrators, world"),
    Field("rate_int", (3,), "rad/s^2", "rate integrators, body"),
    Field("vel_prev", (3,), "m/s", "last velocity"), Field("vel_dot", (3,), "m/s^2", "filtered acceleration"),
    Field("rate_prev", (3,), "rad/s", "last body rates"), Field("rate_dot", (3,), "rad/s^2", "filtered angular accel."),
    Field("init", (1,), "-", "0 until the first tick (nothing to differentiate)"),
    Field("out", (8,), "N, N m, rad", "outputs (quad_mj.sim.kernels.OUT)"),
    Field("rate_sp", (3,), "rad/s", "last body-rate setpoint"),
    Field("acc_sp", (3,), "m/s^2", "last acceleration setpoint, world"),
])
"""The PID's workspace (per-axis triples: x y z or roll pitch yaw)."""
(POS_P, VEL_P, VEL_I, VEL_D, ATT_P, RATE_P, RATE_I, RATE_D, RATE_MAX, RATE_ILIM, W_M, W_G, W_J, W_TANTILT, W_MINAZ,
 W_MAXUT, W_VILIM, W_YAWW, W_DT, W_AV, W_AR, VINT, RINT, VPREV, VDOT, WPREV, WDOT, W_INIT, OUT, W_RATESP,
 W_ACCSP) = PID_WS.offsets(*(f.name for f in PID_WS.fields))
O_UT, O_TX, O_TY, O_TZ, O_ROLLD, O_PITCHD, O_YAWD, O_SAT = range(8)  # within out (quad_mj.sim.kernels.OUT)
WS_SIZE = PID_WS.size
_STATE = slice(VINT, W_INIT + 1)
I_FACTOR_RATE = math.radians(400.0)
"""Rate error (rad/s) at which PX4's i_factor reaches 0."""


def _vec3(path: str, v: list[float], lo: float = 0.0, strict: bool = False) -> None:
    check(len(v) == 3, path, f"needs 3 values, got {len(v)}")
    ok = all(math.isfinite(x) and (x > lo if strict else x >= lo) and x <= MAX_GAIN for x in v)
    check(ok, path, f"every value must be {'>' if strict else '>='} {lo:g} and <= {MAX_GAIN:g}, got {v}")


@dataclasses.dataclass
class PIDParams:
    """Gains of :mod:`~quad_mj.controllers.pid` (``controller.params``), acceleration units.

    Position and velocity lists are per world axis (x, y, z); attitude and rate lists per
    body axis (roll, pitch, yaw).
    """

    pos_p: list[float] = dataclasses.field(default_factory=lambda: [2.0, 2.0, 2.0])
    """Position P, 1/s (velocity setpoint per metre of error)."""
    vel_p: list[float] = dataclasses.field(default_factory=lambda: [5.0, 5.0, 6.0])
    """Velocity P, 1/s (m/s^2 per m/s)."""
    vel_i: list[float] = dataclasses.field(default_factory=lambda: [1.0, 1.0, 10.0])
    """Velocity I, 1/s^2."""
    vel_d: list[float] = dataclasses.field(default_factory=lambda: [0.1, 0.1, 0.0])
    """Velocity D on the measured acceleration, dimensionless (m/s^2 per m/s^2)."""
    vel_i_limit: float = 9.81
    """Bound of each velocity integrator, m/s^2 (PX4 bounds z's at g)."""
    vel_d_cutoff_hz: float = 5.0
    """Low-pass cut-off of the velocity derivative, Hz (PX4 MPC_VELD_LP)."""
    att_p: list[float] = dataclasses.field(default_factory=lambda: [6.5, 6.5, 2.8])
    """Attitude P, 1/s (body-rate setpoint per radian; PX4 MC_ROLL_P, MC_PITCH_P, MC_YAW_P)."""
    yaw_weight: float = 0.4
    """Weight of the yaw error against roll/pitch, in (0, 1] (PX4 MC_YAW_WEIGHT)."""
    max_rate_deg: list[float] = dataclasses.field(default_factory=lambda: [220.0, 220.0, 200.0])
    """Body-rate setpoint limits, deg/s (PX4 MC_ROLLRATE_MAX, MC_PITCHRATE_MAX, MC_YAWRATE_MAX)."""
    rate_p: list[float] = dataclasses.field(default_factory=lambda: [26.0, 26.0, 11.2])
    """Body-rate P, 1/s (rad/s^2 per rad/s)."""
    rate_i: list[float] = dataclasses.field(default_factory=lambda: [35.0, 35.0, 5.6])
    """Body-rate I, 1/s^2."""
    rate_d: list[float] = dataclasses.field(default_factory=lambda: [0.5, 0.5, 0.0])
    """Body-rate D on the measured angular acceleration, dimensionless."""
    rate_i_limit: list[float] = dataclasses.field(default_factory=lambda: [10.0, 10.0, 5.0])
    """Bound of each rate integrator, rad/s^2."""
    rate_d_cutoff_hz: float = 30.0
    """Low-pass cut-off of the angular-acceleration estimate, Hz (PX4 IMU_DGYRO_CUTOFF)."""

    def validate(self, path: str) -> None:
        for k in ("pos_p", "vel_p", "att_p", "rate_p", "max_rate_deg"):
            _vec3(f"{path}.{k}", getattr(self, k), strict=True)
        for k in ("vel_i", "vel_d", "rate_i", "rate_d", "rate_i_limit"):
            _vec3(f"{path}.{k}", getattr(self, k))
        check(self.vel_i_limit >= 0, f"{path}.vel_i_limit", f"must be >= 0, got {self.vel_i_limit}")
        check(0 < self.yaw_weight <= 1, f"{path}.yaw_weight", f"must be in (0, 1], got {self.yaw_weight}")
        for k in ("vel_d_cutoff_hz", "rate_d_cutoff_hz"):
            check(getattr(self, k) > 0, f"{path}.{k}", f"must be > 0, got {getattr(self, k)}")


# ---------------------------------------------------------------- quaternion helpers (wxyz, Hamilton)
@njit(inline=True)
def qmul(aw: float, ax: float, ay: float, az: float, bw: float, bx: float, by: float,
         bz: float) -> tuple[float, float, float, float]:
    """Hamilton product a * b."""
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


@njit(inline=True)
def quat_from_rot(r00: float, r01: float, r02: float, r10: float, r11: float, r12: float, r20: float,
                  r21: float, r22: float) -> tuple[float, float, float, float]:
    """Unit quaternion (w >= 0) of a rotation matrix (row major), Shepperd's method."""
    tr = r00 + r11 + r22
    if tr > 0.0:
        s = math.sqrt(tr + 1.0) * 2.0
        w, x, y, z = 0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s
    elif r00 > r11 and r00 > r22:
        s = math.sqrt(1.0 + r00 - r11 - r22) * 2.0
        w, x, y, z = (r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s
    elif r11 > r22:
        s = math.sqrt(1.0 + r11 - r00 - r22) * 2.0
        w, x, y, z = (r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s
    else:
        s = math.sqrt(1.0 + r22 - r00 - r11) * 2.0
        w, x, y, z = (r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s
    if w < 0.0:
        return -w, -x, -y, -z
    return w, x, y, z


@njit(inline=True)
def quat_between(sx: float, sy: float, sz: float, dx: float, dy: float,
                 dz: float) -> tuple[float, float, float, float]:
    """The shortest rotation taking unit vector s to unit vector d (PX4 ``Quatf(src, dst)``)."""
    cx, cy, cz = sy * dz - sz * dy, sz * dx - sx * dz, sx * dy - sy * dx
    dot = sx * dx + sy * dy + sz * dz
    if math.sqrt(cx * cx + cy * cy + cz * cz) < 1e-5 and dot < 0.0:  # opposite: 180 deg about an axis _|_ s
        ax, ay, az = abs(sx), abs(sy), abs(sz)
        if ax < ay:
            ex, ey, ez = (1.0, 0.0, 0.0) if ax < az else (0.0, 0.0, 1.0)
        else:
            ex, ey, ez = (0.0, 1.0, 0.0) if ay < az else (0.0, 0.0, 1.0)
        w = 0.0
        cx, cy, cz = sy * ez - sz * ey, sz * ex - sx * ez, sx * ey - sy * ex
    else:
        w = dot + 1.0
    n = math.sqrt(w * w + cx * cx + cy * cy + cz * cz)
    return w / n, cx / n, cy / n, cz / n


@njit(inline=True)
def attitude_rate_setpoint(qw: float, qx: float, qy: float, qz: float, zx: float, zy: float, zz: float,
                           psi_d: float, yaw_w: float) -> tuple[float, float, float, float, float, float, float]:
    """PX4's attitude error: (2 vec(q^-1 q_d') (3,), roll_d, pitch_d, yaw_d of R_sp) for the
    attitude q (wxyz, body to world), the desired thrust axis z (unit, world) and yaw psi_d (rad).

    R_sp = [x y z] with x = y_C x z / |y_C x z|, y_C = (-sin psi_d, cos psi_d, 0), y = z x x
    (PX4 ``bodyzToAttitude``); q_d' keeps R_sp's tilt and ``yaw_w`` of its yaw error
    (``AttitudeControl::update``). The error is a vector of the body frame, rad (2 sin(angle/2)
    times the axis), from the canonical (w >= 0) quaternion, so yaw needs no wrapping.
    """
    sp, cp = math.sin(psi_d), math.cos(psi_d)
    xx, xy, xz = cp * zz, sp * zz, -sp * zy - cp * zx  # y_C x z
    n = math.sqrt(xx * xx + xy * xy + xz * xz)
    xx, xy, xz = xx / n, xy / n, xz / n
    yx, yy, yz = zy * xz - zz * xy, zz * xx - zx * xz, zx * xy - zy * xx
    dw, dx, dy, dz = quat_from_rot(xx, yx, zx, xy, yy, zy, xz, yz, zz)
    # current body z axis in the world: third column of R(q)
    ex = 2.0 * (qx * qz + qw * qy)
    ey = 2.0 * (qy * qz - qw * qx)
    ez = 1.0 - 2.0 * (qx * qx + qy * qy)
    rw, rx, ry, rz = quat_between(ex, ey, ez, zx, zy, zz)
    if abs(rx) > 1.0 - 1e-5 or abs(ry) > 1.0 - 1e-5:
        rw, rx, ry, rz = dw, dx, dy, dz
    else:
        rw, rx, ry, rz = qmul(rw, rx, ry, rz, qw, qx, qy, qz)  # reduced desired attitude (tilt only)
    mw, mx, my, mz = qmul(rw, -rx, -ry, -rz, dw, dx, dy, dz)  # the yaw left: (cos a/2, 0, 0, sin a/2)
    if mw < 0.0:
        mw, mz = -mw, -mz
    mw = max(-1.0, min(1.0, mw))
    mz = max(-1.0, min(1.0, mz))
    fw, fx, fy, fz = qmul(rw, rx, ry, rz, math.cos(yaw_w * math.acos(mw)), 0.0, 0.0, math.sin(yaw_w * math.asin(mz)))
    ew, ex_, ey_, ez_ = qmul(qw, -qx, -qy, -qz, fw, fx, fy, fz)
    if ew < 0.0:
        ex_, ey_, ez_ = -ex_, -ey_, -ez_
    roll_d = math.atan2(yz, zz)
    pitch_d = -math.asin(max(-1.0, min(1.0, xz)))
    return 2.0 * ex_, 2.0 * ey_, 2.0 * ez_, roll_d, pitch_d, psi_d


@njit(inline=True)
def _filtered_rate(ws: np.ndarray, prev: int, der: int, i: int, v: float, dt: float, alpha: float,
                   first: bool) -> float:
    """Low-passed finite difference of v (first tick: 0); updates ws[prev + i], ws[der + i]."""
    if first:
        ws[der + i] = 0.0
    else:
        ws[der + i] += alpha * ((v - ws[prev + i]) / dt - ws[der + i])
    ws[prev + i] = v
    return ws[der + i]


@njit
def pid_step(st: np.ndarray, so: int, ref: np.ndarray, ro: int, ws: np.ndarray, wo: int) -> None:
    """One control tick of the cascaded PID (the module docstring's loops).

    st[so:so+20]: the state in :class:`quad_mj.types.State` slot order; ref[ro:ro+12]: the
    reference in :class:`quad_mj.types.RefSample` slot order; ws[wo:wo+WS_SIZE]: the
    controller's workspace (gains, model, limits, integrators, filters). Writes the wrench
    [U_t N, tau N m (body)], the logged attitude reference and the setpoints into ws and
    advances the integrators and filters; allocates nothing.
    """
    dt = ws[wo + W_DT]
    g = ws[wo + W_G]
    first = ws[wo + W_INIT] == 0.0
    ws[wo + W_INIT] = 1.0
    av, ar = ws[wo + W_AV], ws[wo + W_AR]
    # ---- position P, velocity PID: acceleration setpoint (world, z up, without gravity) -------
    ax = ay = az = 0.0
    evx = evy = evz = 0.0
    for i in range(3):
        v = st[so + S_VX + i]
        vsp = ref[ro + R_VX + i] + ws[wo + POS_P + i] * (ref[ro + R_X + i] - st[so + S_X + i])
        ev = vsp - v
        vd = _filtered_rate(ws, wo + VPREV, wo + VDOT, i, v, dt, av, first)
        ai = ref[ro + R_AX + i] + ws[wo + VEL_P + i] * ev + ws[wo + VINT + i] - ws[wo + VEL_D + i] * vd
        if i == 0:
            ax, evx = ai, ev
        elif i == 1:
            ay, evy = ai, ev
        else:
            az, evz = ai, ev
    ws[wo + W_ACCSP], ws[wo + W_ACCSP + 1], ws[wo + W_ACCSP + 2] = ax, ay, az
    # ---- thrust vector T = a + g e3 with the cascade's limits and PX4's vertical priority ------
    sat = 0.0
    tz = az + g
    low = tz <= ws[wo + W_MINAZ]
    if low:
        tz = ws[wo + W_MINAZ]
        sat = 1.0
    tx, ty = ax, ay
    hmax = ws[wo + W_TANTILT] * tz
    hn = math.sqrt(tx * tx + ty * ty)
    if hn > hmax:
        tx, ty = tx * hmax / hn, ty * hmax / hn
        hn = hmax
        sat = 1.0
    tmax = ws[wo + W_MAXUT] / ws[wo + W_M]
    high = tz >= tmax
    if high:
        tz = tmax
        sat = 1.0
    hxy = math.sqrt(max(0.0, tmax * tmax - tz * tz))
    if hn > hxy:
        k = hxy / hn if hn > 0.0 else 0.0
        tx, ty = tx * k, ty * k
        sat = 1.0
    # ---- anti-windup and the velocity integrators ----------------------------------------------
    if (high and evz >= 0.0) or (low and evz <= 0.0):
        evz = 0.0
    if ax * ax + ay * ay > tx * tx + ty * ty:  # tracking anti-windup on the produced x, y
        kaw = 2.0 / ws[wo + VEL_P]
        evx -= kaw * (ax - tx)
        evy -= kaw * (ay - ty)
    lim = ws[wo + W_VILIM]
    for i, e in enumerate((evx, evy, evz)):
        vi = ws[wo + VINT + i] + ws[wo + VEL_I + i] * e * dt
        ws[wo + VINT + i] = max(-lim, min(lim, vi))
    m = ws[wo + W_M]
    tn = math.sqrt(tx * tx + ty * ty + tz * tz)
    ut = m * tn
    # ---- attitude P: body-rate setpoint ---------------------------------------------------------
    qw, qx, qy, qz = st[so + S_QW], st[so + S_QX], st[so + S_QY], st[so + S_QZ]
    psi_d = ref[ro + R_YAW]
    e0, e1, e2, roll_d, pitch_d, yaw_d = attitude_rate_setpoint(qw, qx, qy, qz, tx / tn, ty / tn, tz / tn,
                                                                psi_d, ws[wo + W_YAWW])
    # world z axis in the body frame (third row of R): the yaw-rate feed-forward's direction
    r20 = 2.0 * (qx * qz - qw * qy)
    r21 = 2.0 * (qy * qz + qw * qx)
    r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
    yr = ref[ro + R_YAW_RATE]
    # ---- body-rate PID: angular acceleration, then tau = J alpha ---------------------------------
    al0 = al1 = al2 = 0.0
    for i, (e, ff) in enumerate(((e0, r20), (e1, r21), (e2, r22))):
        wsp = ws[wo + ATT_P + i] * e + ff * yr
        wmax = ws[wo + RATE_MAX + i]
        wsp = max(-wmax, min(wmax, wsp))
        ws[wo + W_RATESP + i] = wsp
        w = st[so + S_P + i]
        er = wsp - w
        wd = _filtered_rate(ws, wo + WPREV, wo + WDOT, i, w, dt, ar, first)
        ali = ws[wo + RATE_P + i] * er + ws[wo + RINT + i] - ws[wo + RATE_D + i] * wd
        fi = er / I_FACTOR_RATE
        fi = max(0.0, 1.0 - fi * fi)
        ri = ws[wo + RINT + i] + fi * ws[wo + RATE_I + i] * er * dt
        rl = ws[wo + RATE_ILIM + i]
        ws[wo + RINT + i] = max(-rl, min(rl, ri))
        if i == 0:
            al0 = ali
        elif i == 1:
            al1 = ali
        else:
            al2 = ali
    j = wo + W_J
    out = wo + OUT
    ws[out + O_UT] = ut
    ws[out + O_TX] = ws[j] * al0 + ws[j + 1] * al1 + ws[j + 2] * al2
    ws[out + O_TY] = ws[j + 3] * al0 + ws[j + 4] * al1 + ws[j + 5] * al2
    ws[out + O_TZ] = ws[j + 6] * al0 + ws[j + 7] * al1 + ws[j + 8] * al2
    ws[out + O_ROLLD], ws[out + O_PITCHD], ws[out + O_YAWD] = roll_d, pitch_d, yaw_d
    ws[out + O_SAT] = sat


def _lowpass_alpha(cutoff_hz: float, dt: float) -> float:
    """Coefficient of the discrete first-order low-pass y += alpha (u - y) for a cut-off (Hz)."""
    tau = 1.0 / (2.0 * math.pi * cutoff_hz)
    return dt / (tau + dt)


@register("pid")
class PID(CompiledController):
    """PX4's cascade of position P, velocity PID, attitude P and body-rate PID; the tick is
    :func:`pid_step`.

    ``ws`` (WS_SIZE,) is the workspace the kernel runs on (filled once here from the airframe,
    ``controller.limits`` and ``controller.params``); ``vel_int`` (m/s^2, world) and
    ``rate_int`` (rad/s^2, body) are views of the integrators, ``rate_sp`` (rad/s) and
    ``acc_sp`` (m/s^2) of the last setpoints.
    """

    Params = PIDParams
    workspace = PID_WS
    kernel = pid_step

    def __init__(self, airframe: Airframe, cfg: ControllerCfg, dt: float, params: PIDParams | None = None) -> None:
        super().__init__(airframe, cfg, dt, params)
        p, lim = self.params, cfg.limits
        ws = self.ws
        ws[POS_P : POS_P + 3], ws[VEL_P : VEL_P + 3] = p.pos_p, p.vel_p
        ws[VEL_I : VEL_I + 3], ws[VEL_D : VEL_D + 3] = p.vel_i, p.vel_d
        # PX4 AttitudeControl::setProportionalGain: the yaw gain compensates the yaw weight
        ws[ATT_P : ATT_P + 3] = (p.att_p[0], p.att_p[1], p.att_p[2] / p.yaw_weight)
        ws[RATE_P : RATE_P + 3], ws[RATE_I : RATE_I + 3] = p.rate_p, p.rate_i
        ws[RATE_D : RATE_D + 3], ws[RATE_ILIM : RATE_ILIM + 3] = p.rate_d, p.rate_i_limit
        ws[RATE_MAX : RATE_MAX + 3] = np.radians(p.max_rate_deg)
        fill_model_and_limits(self.v, airframe, lim)
        ws[W_VILIM], ws[W_YAWW], ws[W_DT] = p.vel_i_limit, p.yaw_weight, dt
        ws[W_AV], ws[W_AR] = _lowpass_alpha(p.vel_d_cutoff_hz, dt), _lowpass_alpha(p.rate_d_cutoff_hz, dt)

    def _bound(self) -> None:
        super()._bound()
        v = self.v
        self.vel_int, self.rate_int, self.rate_sp, self.acc_sp = v.vel_int, v.rate_int, v.rate_sp, v.acc_sp

    def reset(self) -> None:
        self.ws[_STATE] = 0.0
        self.OUT[:] = 0.0
        self.rate_sp[:] = 0.0
        self.acc_sp[:] = 0.0
        self.ut, self.tx, self.ty, self.tz = self.airframe.weight, 0.0, 0.0, 0.0
        self.saturated = False

    def diagnostics(self) -> dict[str, Any]:
        return {"vel_int": self.vel_int.tolist(), "rate_int": self.rate_int.tolist(),
                "rate_sp": self.rate_sp.tolist()}
