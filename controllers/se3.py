"""The geometric tracking controller on SE(3) (``controller.name: se3``), a standard baseline.

Reference: T. Lee, M. Leok, N. H. McClamroch, "Geometric tracking control of a quadrotor
UAV on SE(3)", 49th IEEE Conference on Decision and Control (CDC), 2010, pp. 5420-5425,
doi 10.1109/CDC.2010.5717652 (arXiv:1003.2005); the equation numbers below are that paper's.
Lee writes the world and body z axes down (thrust -f R e3, gravity +m g e3); quad-mj is z up
(MuJoCo's frames), so gravity and the thrust change sign and nothing else.

Position (world frame, z up; e3 = (0, 0, 1)); every gain is in acceleration units, so the
nominal mass m and inertia J (the airframe's) scale them and one set flies every airframe::

    e_x = x - x_d,  e_v = v - v_d
    a   = -k_x e_x - k_v e_v + x_d'' + g e3                     (desired force / m, Lee Eq 15)
    U_t = m a . R e3                                           (thrust along the body z axis)

Before the desired attitude is formed, ``a`` gets the limits the paper's cascade uses
(``controller.limits``, :class:`~quad_mj.controllers.cascade.LimitsCfg`): ``a_z >=
min_vertical_accel g`` and ``|(a_x, a_y)| <= tan(max_tilt) a_z``; afterwards ``0 <= U_t <=
max_thrust_frac`` of the airframe's maximum. Desired attitude R_d = [b1d, b2d, b3d]::

    b3d = a / |a|,  b1c = (cos psi_d, sin psi_d, 0),  b2d = b3d x b1c / |b3d x b1c|,  b1d = b2d x b3d

Attitude error on SO(3), not Euler angles (Lee Eqs 10-11)::

    e_R = 1/2 vee(R_d^T R - R^T R_d),   e_Omega = Omega - R^T R_d Omega_d
    tau = J (-k_R e_R - k_Omega e_Omega - Omega x R^T R_d Omega_d + R^T R_d Omega_d') + Omega x J Omega

(Lee Eq 16 with the gains scaled by J). Omega (body frame) is the state's (p, q, r). The
reference gives position, velocity, acceleration, yaw and its two derivatives but no jerk
or snap, so the desired angular velocity is the reference yaw rate about the world z axis:
``Omega_d = psi_d' R_d^T e3``, ``Omega_d' = psi_d'' R_d^T e3`` (the exact Omega_d when the
thrust direction is constant; the tilt rates of R_d are left to the feedback).

Default gains are RotorPy 3.0.0's ``SE3Control`` (position k_x = (6.5, 6.5, 15) 1/s^2,
k_v = (4, 4, 9) 1/s; attitude k_R = 310 1/s^2, k_Omega = 57 1/s, which RotorPy also
multiplies by its mass and inertia). With zero reference yaw rate and inactive limits the
wrench equals RotorPy's to rounding (``tests/unit/test_se3.py``, which runs RotorPy's own code
when it is installed; ``examples/rotorpy_se3.py`` flies it in quad-mj). RotorPy's
``w_des = (0, 0, psi_d')`` in the body frame is where the two differ otherwise.

The tick is the compiled kernel :func:`se3_step` on the controller's flat workspace
(offsets below); :class:`SE3` owns the workspace and fills it once from the config.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from quad_mj.cfgbase import MAX_GAIN, check
from quad_mj.controllers.base import CompiledController, register
from quad_mj.controllers.cascade import fill_model_and_limits, limit_tilt
from quad_mj.jit import njit
from quad_mj.types import (
    R_AX,
    R_AY,
    R_AZ,
    R_VX,
    R_VY,
    R_VZ,
    R_X,
    R_Y,
    R_YAW,
    R_YAW_ACC,
    R_YAW_RATE,
    R_Z,
    S_P,
    S_Q,
    S_QW,
    S_QX,
    S_QY,
    S_QZ,
    S_R,
    S_VX,
    S_VY,
    S_VZ,
    S_X,
    S_Y,
    S_Z,
)
from quad_mj.workspace import Field, Workspace

if TYPE_CHECKING:
    from quad_mj.config import ControllerCfg
    from quad_mj.vehicle.airframe import Airframe

__all__ = ["SE3", "SE3Params", "se3_step", "attitude_error", "desired_rotation", "WS_SIZE"]

SE3_WS = Workspace("se3", [
    Field("k_x", (3,), "1/s^2", "position gain, world x y z"), Field("k_v", (3,), "1/s", "velocity gain"),
    Field("k_R", (3,), "1/s^2", "attitude gain, body axes"), Field("k_Omega", (3,), "1/s", "angular-velocity gain"),
    Field("mass", (1,), "kg", "nominal mass"), Field("g", (1,), "m/s^2", "gravity"),
    Field("inertia", (3, 3), "kg m^2", "nominal inertia J about the CoM, body frame, row major"),
    Field("tan_tilt", (1,), "-", "tan of the tilt limit"), Field("min_az", (1,), "m/s^2", "lowest a_z"),
    Field("max_ut", (1,), "N", "thrust cap"),
    Field("out", (8,), "N, N m, rad", "outputs (quad_mj.sim.kernels.OUT)"),
    Field("e_R", (3,), "rad", "last attitude error on SO(3), body"),
    Field("e_Omega", (3,), "rad/s", "last angular-velocity error, body"),
])
"""The SE(3) controller's workspace."""
KX, KV, KR, KW, W_M, W_G, W_J, W_TANTILT, W_MINAZ, W_MAXUT, OUT, W_ER, W_EW = SE3_WS.offsets(
    *(f.name for f in SE3_WS.fields))
O_UT, O_TX, O_TY, O_TZ, O_ROLLD, O_PITCHD, O_YAWD, O_SAT = range(8)  # within out (quad_mj.sim.kernels.OUT)
WS_SIZE = SE3_WS.size


def _vec3(path: str, v: list[float]) -> None:
    check(len(v) == 3, path, f"needs 3 values (x, y, z), got {len(v)}")
    check(all(math.isfinite(x) and 0 < x <= MAX_GAIN for x in v), path,
          f"every gain must be > 0 and <= {MAX_GAIN:g}, got {v}")


@dataclasses.dataclass
class SE3Params:
    """Gains of :mod:`~quad_mj.controllers.se3` (``controller.params``), acceleration units."""

    k_x: list[float] = dataclasses.field(default_factory=lambda: [6.5, 6.5, 15.0])
    """Position gain per world axis x, y, z, 1/s^2 (times m: N/m)."""
    k_v: list[float] = dataclasses.field(default_factory=lambda: [4.0, 4.0, 9.0])
    """Velocity gain per world axis, 1/s."""
    k_R: list[float] = dataclasses.field(default_factory=lambda: [310.0, 310.0, 310.0])
    """Attitude gain per body axis, 1/s^2 (times J: N m/rad)."""
    k_Omega: list[float] = dataclasses.field(default_factory=lambda: [57.0, 57.0, 57.0])
    """Angular-velocity gain per body axis, 1/s."""

    def validate(self, path: str) -> None:
        for k in ("k_x", "k_v", "k_R", "k_Omega"):
            _vec3(f"{path}.{k}", getattr(self, k))


@njit
def desired_rotation(ax: float, ay: float, az: float, psi: float) -> tuple[float, float, float, float, float,
                                                                           float, float, float, float]:
    """R_d = [b1d b2d b3d] (columns) from the desired force direction (ax, ay, az) and yaw psi
    (rad): b3d along a, b2d = b3d x b1c normalised, b1d = b2d x b3d. Returns R_d row major."""
    n = math.sqrt(ax * ax + ay * ay + az * az)
    b3x, b3y, b3z = ax / n, ay / n, az / n
    c1x, c1y = math.cos(psi), math.sin(psi)
    # b3d x b1c with b1c = (c1x, c1y, 0)
    b2x, b2y, b2z = -b3z * c1y, b3z * c1x, b3x * c1y - b3y * c1x
    n2 = math.sqrt(b2x * b2x + b2y * b2y + b2z * b2z)
    b2x, b2y, b2z = b2x / n2, b2y / n2, b2z / n2
    b1x, b1y, b1z = b2y * b3z - b2z * b3y, b2z * b3x - b2x * b3z, b2x * b3y - b2y * b3x
    return b1x, b2x, b3x, b1y, b2y, b3y, b1z, b2z, b3z


@njit
def quat_to_rot(qw: float, qx: float, qy: float, qz: float) -> tuple[float, float, float, float, float, float,
                                                                     float, float, float]:
    """Rotation matrix (body to world, row major) of a unit quaternion (MuJoCo's wxyz)."""
    return (1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy - qw * qz), 2.0 * (qx * qz + qw * qy),
            2.0 * (qx * qy + qw * qz), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz - qw * qx),
            2.0 * (qx * qz - qw * qy), 2.0 * (qy * qz + qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy))


@njit
def attitude_error(r00: float, r01: float, r02: float, r10: float, r11: float, r12: float, r20: float,
                   r21: float, r22: float, d00: float, d01: float, d02: float, d10: float, d11: float,
                   d12: float, d20: float, d21: float, d22: float) -> tuple[float, float, float]:
    """e_R = 1/2 vee(R_d^T R - R^T R_d) (Lee Eq 10) for R (r..) and R_d (d..), row major.

    With M = R_d^T R (M_ij = column i of R_d . column j of R) the skew part's vee is
    ((M_21 - M_12)/2, (M_02 - M_20)/2, (M_10 - M_01)/2).
    """
    m01 = d00 * r01 + d10 * r11 + d20 * r21
    m02 = d00 * r02 + d10 * r12 + d20 * r22
    m10 = d01 * r00 + d11 * r10 + d21 * r20
    m12 = d01 * r02 + d11 * r12 + d21 * r22
    m20 = d02 * r00 + d12 * r10 + d22 * r20
    m21 = d02 * r01 + d12 * r11 + d22 * r21
    return 0.5 * (m21 - m12), 0.5 * (m02 - m20), 0.5 * (m10 - m01)


@njit
def se3_step(st: np.ndarray, so: int, ref: np.ndarray, ro: int, ws: np.ndarray, wo: int) -> None:
    """One control tick of the SE(3) controller (the module docstring's equations).

    st[so:so+20]: the state in :class:`quad_mj.types.State` slot order; ref[ro:ro+12]: the
    reference in :class:`quad_mj.types.RefSample` slot order; ws[wo:wo+WS_SIZE]: the
    controller's workspace (gains, m, g, J, limits). Writes the wrench [U_t N, tau N m (body)],
    the logged attitude reference and e_R, e_Omega into ws; allocates nothing.
    """
    g = ws[wo + W_G]
    # ---- translational error and desired force per unit mass (Lee Eq 15) -------------------
    ax = (-ws[wo + KX] * (st[so + S_X] - ref[ro + R_X]) - ws[wo + KV] * (st[so + S_VX] - ref[ro + R_VX])
          + ref[ro + R_AX])
    ay = (-ws[wo + KX + 1] * (st[so + S_Y] - ref[ro + R_Y]) - ws[wo + KV + 1] * (st[so + S_VY] - ref[ro + R_VY])
          + ref[ro + R_AY])
    az = (-ws[wo + KX + 2] * (st[so + S_Z] - ref[ro + R_Z]) - ws[wo + KV + 2] * (st[so + S_VZ] - ref[ro + R_VZ])
          + ref[ro + R_AZ] + g)
    # ---- the cascade's limits (LimitsCfg): no free fall, tilt of the thrust axis ---------------
    ax, ay, az, sat = limit_tilt(ax, ay, az, ws[wo + W_TANTILT], ws[wo + W_MINAZ])
    # ---- thrust: the desired force projected on the body z axis ---------------------------------
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = quat_to_rot(st[so + S_QW], st[so + S_QX], st[so + S_QY],
                                                              st[so + S_QZ])
    m = ws[wo + W_M]
    ut = m * (ax * r02 + ay * r12 + az * r22)
    if ut < 0.0:
        ut = 0.0
        sat = 1.0
    if ut > ws[wo + W_MAXUT]:
        ut = ws[wo + W_MAXUT]
        sat = 1.0
    # ---- desired attitude and the errors on SO(3) (Lee Eqs 10-11) ------------------------------
    psi_d = ref[ro + R_YAW]
    d00, d01, d02, d10, d11, d12, d20, d21, d22 = desired_rotation(ax, ay, az, psi_d)
    erx, ery, erz = attitude_error(r00, r01, r02, r10, r11, r12, r20, r21, r22,
                                   d00, d01, d02, d10, d11, d12, d20, d21, d22)
    # R^T R_d Omega_d = psi_d' R^T e3 (Omega_d = psi_d' R_d^T e3), same for Omega_d'
    wdx, wdy, wdz = ref[ro + R_YAW_RATE] * r20, ref[ro + R_YAW_RATE] * r21, ref[ro + R_YAW_RATE] * r22
    p, q, r = st[so + S_P], st[so + S_Q], st[so + S_R]
    ewx, ewy, ewz = p - wdx, q - wdy, r - wdz
    ya = ref[ro + R_YAW_ACC]
    # angular acceleration command (Lee Eq 16 / J), then tau = J alpha + Omega x J Omega
    alx = -ws[wo + KR] * erx - ws[wo + KW] * ewx - (q * wdz - r * wdy) + ya * r20
    aly = -ws[wo + KR + 1] * ery - ws[wo + KW + 1] * ewy - (r * wdx - p * wdz) + ya * r21
    alz = -ws[wo + KR + 2] * erz - ws[wo + KW + 2] * ewz - (p * wdy - q * wdx) + ya * r22
    j = wo + W_J
    jwx = ws[j] * p + ws[j + 1] * q + ws[j + 2] * r
    jwy = ws[j + 3] * p + ws[j + 4] * q + ws[j + 5] * r
    jwz = ws[j + 6] * p + ws[j + 7] * q + ws[j + 8] * r
    out = wo + OUT
    ws[out + O_UT] = ut
    ws[out + O_TX] = ws[j] * alx + ws[j + 1] * aly + ws[j + 2] * alz + (q * jwz - r * jwy)
    ws[out + O_TY] = ws[j + 3] * alx + ws[j + 4] * aly + ws[j + 5] * alz + (r * jwx - p * jwz)
    ws[out + O_TZ] = ws[j + 6] * alx + ws[j + 7] * aly + ws[j + 8] * alz + (p * jwy - q * jwx)
    # logged attitude reference: R_d's ZYX roll and pitch, the reference yaw
    ws[out + O_ROLLD] = math.atan2(d21, d22)
    ws[out + O_PITCHD] = -math.asin(max(-1.0, min(1.0, d20)))
    ws[out + O_YAWD] = psi_d
    ws[out + O_SAT] = sat
    ws[wo + W_ER], ws[wo + W_ER + 1], ws[wo + W_ER + 2] = erx, ery, erz
    ws[wo + W_EW], ws[wo + W_EW + 1], ws[wo + W_EW + 2] = ewx, ewy, ewz


@register("se3")
class SE3(CompiledController):
    """Lee, Leok & McClamroch's geometric controller; the tick is :func:`se3_step`.

    ``ws`` (WS_SIZE,) is the workspace the kernel runs on (filled once here from the airframe,
    ``controller.limits`` and ``controller.params``); ``e_R``, ``e_Omega`` (3,) are views of
    the last attitude errors (rad, rad/s, body frame).
    """

    Params = SE3Params
    workspace = SE3_WS
    kernel = se3_step

    def __init__(self, airframe: Airframe, cfg: ControllerCfg, dt: float, params: SE3Params | None = None) -> None:
        super().__init__(airframe, cfg, dt, params)
        p, lim = self.params, cfg.limits
        ws = self.ws
        ws[KX : KX + 3], ws[KV : KV + 3] = p.k_x, p.k_v
        ws[KR : KR + 3], ws[KW : KW + 3] = p.k_R, p.k_Omega
        fill_model_and_limits(self.v, airframe, lim)

    def _bound(self) -> None:
        super()._bound()
        self.e_R, self.e_Omega = self.v.e_R, self.v.e_Omega

    def reset(self) -> None:
        self.OUT[:] = 0.0
        self.e_R[:] = 0.0
        self.e_Omega[:] = 0.0
        self.ut, self.tx, self.ty, self.tz = self.airframe.weight, 0.0, 0.0, 0.0
        self.saturated = False

    def diagnostics(self) -> dict[str, Any]:
        return {"e_R": self.e_R.tolist(), "e_Omega": self.e_Omega.tolist()}
