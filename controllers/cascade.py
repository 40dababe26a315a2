"""The cascade both paper controllers share: GFTSM position loop -> Eq (2.5) -> GFTSM
attitude loop -> body torques.

Channels (quad-mj order; the paper's i in brackets): 0 x [5], 1 y [6], 2 z [4],
3 roll [1], 4 pitch [2], 5 yaw [3]. Each channel works in acceleration units:

* error ``e = x - x_d`` (Eq 2.6; yaw wrapped to (-pi, pi]), ``e' = x' - x_d'`` (2.7);
* surface ``s = e' + alpha e + beta sig(e)^{q/r}`` (2.9);
* command ``u = u_eq + u_sw``, ``u_sw = -lambda s - delta sig(s)^{q/r}`` (2.12), where
  the equivalent control ``u_eq`` is what the two controllers do differently
  (:meth:`CascadeGFTSM.equivalent`).

The position commands are the virtual accelerations U4 = x'', U5 = y'', U6 = z''
(world, z up); Eq (2.5) as corrected on the errata page turns them into

* ``U_t = m sqrt(U4^2 + U5^2 + (U6 + g)^2)``
* ``phi_d = asin(m (U4 sin psi - U5 cos psi) / U_t)``
* ``theta_d = atan2(U4 cos psi + U5 sin psi, U6 + g)``

with the nominal mass m. Before the inversion the commanded tilt is limited
(``|(U4, U5)| <= tan(max_tilt) (U6 + g)``, ``U6 + g >= min_vertical_accel g``) and
afterwards ``U_t <= max_thrust_frac`` of the airframe's maximum: without limits a
half-metre initial error already asks for ~70 degrees of tilt (errata).
phi_d and theta_d pass through :class:`SecondOrderFilter` for their derivatives. The
attitude commands are Euler-angle accelerations; the torques are ``tau_i = u_i / b_i``
with Eq (2.3)'s b = (1/Ix, 1/Iy, 1/Iz).

Why acceleration units (errata resolution): with the switching term in torque units
the attitude channel's closed-loop rate is lambda b = 20 / 0.0075 = 2667 1/s, which
a 1 kHz loop cannot realise (lambda b dt > 2). In acceleration units the paper's
gains give rates of 10-20 1/s, and they carry over to other airframes unchanged.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

from quad_mj.controllers.base import Controller
from quad_mj.controllers.filters import SecondOrderFilter

from quad_mj.cfgbase import check

if TYPE_CHECKING:
    from quad_mj.airframe import Airframe
    from quad_mj.config import ControllerCfg
    from quad_mj.types import RefSample, State

__all__ = ["LimitsCfg", "CascadeGFTSM", "invert_position", "CHANNELS"]

CHANNELS = ("x", "y", "z", "roll", "pitch", "yaw")
_PI = math.pi
_TWO_PI = 2.0 * math.pi


@dataclasses.dataclass
class LimitsCfg:
    """What the position loop may ask of the vehicle (errata: real vehicles need them)."""

    max_tilt_deg: float = 35.0
    """Largest commanded tilt of the thrust axis from vertical, degrees."""
    min_vertical_accel: float = 0.2
    """Lower bound on U6 + g as a fraction of g (no free-fall commands)."""
    max_thrust_frac: float = 0.9
    """U_t is capped at this fraction of the airframe's maximum collective thrust."""

    def validate(self, path: str) -> None:
        check(0 < self.max_tilt_deg < 90, f"{path}.max_tilt_deg", f"must be in (0, 90), got {self.max_tilt_deg}")
        check(0 < self.min_vertical_accel <= 1, f"{path}.min_vertical_accel",
              f"must be in (0, 1], got {self.min_vertical_accel}")
        check(0 < self.max_thrust_frac <= 1, f"{path}.max_thrust_frac",
              f"must be in (0, 1], got {self.max_thrust_frac}")


def invert_position(u4: float, u5: float, u6: float, psi: float, m: float, g: float) -> tuple[float, float, float]:
    """Eq (2.5), corrected: virtual accelerations (m/s^2, world z up) -> (U_t N, phi_d, theta_d rad)."""
    az = u6 + g
    ut = m * math.sqrt(u4 * u4 + u5 * u5 + az * az)
    sp, cp = math.sin(psi), math.cos(psi)
    phi = math.asin(max(-1.0, min(1.0, m * (u4 * sp - u5 * cp) / ut)))
    theta = math.atan2(u4 * cp + u5 * sp, az)
    return ut, phi, theta


class CascadeGFTSM(Controller):
    """Position and attitude GFTSM loops; subclasses supply :meth:`equivalent`."""

    def __init__(self, airframe: Airframe, cfg: ControllerCfg, dt: float) -> None:
        super().__init__(airframe, cfg, dt)
        self.m = airframe.mass
        self.g = airframe.gravity
        ix, iy, iz = airframe.inertia_diag.tolist()
        self.inertia = (ix, iy, iz)
        # Eq (2.1) constants of the nominal model
        h = airframe.rotor_inertia * airframe.rotor_speed
        self.a1, self.a3, self.a5 = (iy - iz) / ix, (iz - ix) / iy, (ix - iy) / iz
        self.g_roll, self.g_pitch = h / ix, h / iy  # gyroscopic coefficients a2*Omega_r, a4*Omega_r
        gains = [cfg.position] * 3 + [cfg.attitude] * 3
        self._alpha = [gg.alpha for gg in gains]
        self._beta = [gg.beta for gg in gains]
        self._qr = [gg.qr for gg in gains]
        self._lam = [gg.lam for gg in gains]
        self._delta = [gg.delta for gg in gains]
        self._eta = [gg.eta for gg in gains]
        self._lz = [gg.linear_zone for gg in gains]
        self._lzk = [gg.linear_zone ** (gg.qr - 1.0) if gg.linear_zone > 0 else 0.0 for gg in gains]
        lim = cfg.limits
        self._tan_tilt = math.tan(math.radians(lim.max_tilt_deg))
        self._min_az = lim.min_vertical_accel * self.g
        self._max_ut = lim.max_thrust_frac * airframe.max_thrust
        self.f_roll = SecondOrderFilter(cfg.attitude_filter, dt)
        self.f_pitch = SecondOrderFilter(cfg.attitude_filter, dt)
        self.s = [0.0] * 6
        """Sliding variables of the last tick, channel order CHANNELS."""
        self.u = [0.0] * 6
        """Channel commands of the last tick (m/s^2 or rad/s^2)."""
        self.saturated = False

    def reset(self) -> None:
        self.f_roll.reset()
        self.f_pitch.reset()
        self.s[:] = [0.0] * 6
        self.u[:] = [0.0] * 6
        self.ut, self.tx, self.ty, self.tz = self.airframe.weight, 0.0, 0.0, 0.0

    def equivalent(self, i: int, e: float, ed: float, s: float, xd: float, acc_d: float, f_model: float) -> float:
        """u_eq of channel i (acceleration units).

        e, ed: error and its rate; s: surface value; xd: the channel's reference (the
        RBF input x_kd); acc_d: reference acceleration; f_model: the nominal model's
        drift f_i(x) of Eq (2.3) (Euler-rate coupling and gyroscopic terms; 0 for
        positions).
        """
        raise NotImplementedError

    def _channel(self, i: int, e: float, ed: float, xd: float, acc_d: float, f_model: float) -> float:
        qr = self._qr[i]
        ae = abs(e)
        sg = self._lzk[i] * e if ae < self._lz[i] else math.copysign(ae**qr, e)  # sig(e)^{q/r}, boundary layer
        s = ed + self._alpha[i] * e + self._beta[i] * sg  # Eq (2.9)
        as_ = abs(s)
        ss = self._lzk[i] * s if as_ < self._lz[i] else math.copysign(as_**qr, s)  # sig(s)^{q/r}
        u = self.equivalent(i, e, ed, s, xd, acc_d, f_model) - self._lam[i] * s - self._delta[i] * ss  # Eq (2.12)
        self.s[i] = s
        self.u[i] = u
        return u

    def update(self, t: float, st: State, ref: RefSample) -> None:
        ch = self._channel
        # ---- position loop: virtual accelerations U4, U5, U6 (Eq 2.4) -------------------
        u4 = ch(0, st.x - ref.x, st.vx - ref.vx, ref.x, ref.ax, 0.0)
        u5 = ch(1, st.y - ref.y, st.vy - ref.vy, ref.y, ref.ay, 0.0)
        u6 = ch(2, st.z - ref.z, st.vz - ref.vz, ref.z, ref.az, 0.0)
        # ---- limits, then Eq (2.5) -----------------------------------------------------
        az = u6 + self.g
        sat = False
        if az < self._min_az:
            az, sat = self._min_az, True
        hmax = self._tan_tilt * az
        hn = math.sqrt(u4 * u4 + u5 * u5)
        if hn > hmax:
            k = hmax / hn
            u4, u5, sat = u4 * k, u5 * k, True
        ut, phi_d, theta_d = invert_position(u4, u5, az - self.g, st.yaw, self.m, self.g)
        if ut > self._max_ut:
            ut, sat = self._max_ut, True
        self.saturated = sat
        # ---- attitude reference and its derivatives ---------------------------------------
        fr, fp = self.f_roll, self.f_pitch
        fr.step(phi_d)
        fp.step(theta_d)
        psi_d = ref.yaw
        # ---- attitude loop: Euler-angle accelerations (Eq 2.3 with b_i = 1/I_i) -----------
        dphi, dth, dpsi = st.droll, st.dpitch, st.dyaw
        f1 = dth * dpsi * self.a1 - dth * self.g_roll
        f2 = dphi * dpsi * self.a3 + dphi * self.g_pitch
        f3 = dth * dphi * self.a5
        u1 = ch(3, st.roll - fr.y, dphi - fr.yd, fr.y, fr.ydd, f1)
        u2 = ch(4, st.pitch - fp.y, dth - fp.yd, fp.y, fp.ydd, f2)
        ey = (st.yaw - psi_d + _PI) % _TWO_PI - _PI  # wrapped to [-pi, pi)
        u3 = ch(5, ey, dpsi - ref.yaw_rate, psi_d, ref.yaw_acc, f3)
        ix, iy, iz = self.inertia
        self.ut, self.tx, self.ty, self.tz = ut, ix * u1, iy * u2, iz * u3
        self.roll_d, self.pitch_d, self.yaw_d = fr.y, fp.y, psi_d
