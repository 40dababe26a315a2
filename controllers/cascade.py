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

Implementation: the whole tick is the compiled kernel :func:`cascade_step` on one flat
float64 workspace per controller (layout: :class:`Layout`), so the fused closed loop
(:mod:`quad_mj.sim.simulation`) runs it without leaving compiled code; the classes here
own the workspace and expose it by name.
"""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace
from typing import TYPE_CHECKING, Literal

import numpy as np

from quad_mj.cfgbase import check
from quad_mj.controllers.base import CompiledController
from quad_mj.controllers.filters import F_Y, F_YD, F_YDD, SecondOrderFilter, filter_step
from quad_mj.controllers.lag import lag_plan, scaled_gains
from quad_mj.controllers.rbf import RBFNetwork, rbf_step
from quad_mj.controllers.sliding import ChannelGains, sig_lz_k, singular_term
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
    S_DPITCH,
    S_DROLL,
    S_DYAW,
    S_PITCH,
    S_ROLL,
    S_VX,
    S_VY,
    S_VZ,
    S_X,
    S_Y,
    S_YAW,
    S_Z,
)
from quad_mj.workspace import Field, Layout, Workspace

if TYPE_CHECKING:
    from quad_mj.config import ControllerCfg
    from quad_mj.vehicle.airframe import Airframe

__all__ = ["LimitsCfg", "CascadeGFTSM", "authority_tilt_limit", "surface_decel", "invert_position", "cascade_step",
           "CASCADE_WS", "cascade_tick", "CHANNELS", "MODE_RBF", "MODE_MODEL"]

CHANNELS = ("x", "y", "z", "roll", "pitch", "yaw")
MODE_RBF = 0.0
"""u_eq from the RBF networks (GFTSM-RBF)."""
MODE_MODEL = 1.0
"""u_eq from the nominal model plus -k sign(s) (the GFTSM baseline)."""

# per-channel parameter columns of CP (6, NCP); BL .. LCR: the robust options (0: off)
ALPHA, BETA, QR, LAM, DELTA, ETADT, LZ, LZK, KROB, BL, BLK, DFA, LCC, LCR = range(14)
NCP = 14
# global parameters GP (NGP,)
(G_MODE, G_M, G_G, G_IX, G_IY, G_IZ, G_A1, G_A3, G_A5, G_GROLL, G_GPITCH, G_TANTILT, G_MINAZ, G_MAXUT, G_EPS,
 G_RBFK, G_S1, G_S2, G_LEAK, G_WMAX2, G_ATTFF, G_N, G_EMOD) = range(23)
NGP = 23
# outputs (quad_mj.sim.kernels.OUT)
O_UT, O_TX, O_TY, O_TZ, O_ROLLD, O_PITCHD, O_YAWD, O_SAT = range(8)
NOUT = 8

CASCADE_WS = Workspace("cascade", [
    Field("cp", (6, NCP), "-", "per-channel gains (ALPHA .. KROB columns), channel order CHANNELS"),
    Field("gp", (NGP,), "-", "global parameters (G_MODE .. G_N)"),
    Field("f", (2, 4), "rad, rad/s, rad/s^2", "roll_d / pitch_d filter states"),
    Field("fc", (8,), "-", "filter coefficients"),
    Field("s", (6,), "m/s, rad/s", "last sliding surfaces"),
    Field("u", (6,), "m/s^2, rad/s^2", "last channel commands"),
    Field("out", (NOUT,), "N, N m, rad", "outputs (quad_mj.sim.kernels.OUT)"),
    Field("edf", (6,), "m/s, rad/s", "filtered error rates (derivative_filter; unused when off)"),
    Field("lc", (6,), "m/s^2, rad/s^2", "lag compensation's lead-filter states (unused when off)"),
    Field("c", ("n",), "-", "RBF centres"),
    Field("w", (6, "n"), "m/s^2, rad/s^2", "RBF weights per channel"),
    Field("h", (6, "n"), "-", "last RBF basis per channel"),
])
"""The cascade's workspace for n RBF centres (the RBF blocks last: every other offset is fixed)."""
oGP, oF, oFC, oS, oU, oOUT, oEDF, oLC, oC = CASCADE_WS.offsets("gp", "f", "fc", "s", "u", "out", "edf", "lc", "c")


@njit(inline=True)
def offsets(n: int) -> tuple[int, int, int, int, int, int, int, int, int, int]:
    """(GP, C, W, H, F, FC, S, U, OUT, size) offsets of the workspace for n centres (CP at 0):
    :data:`CASCADE_WS`'s layout, for the kernels (the RBF blocks' offsets depend on n)."""
    oW = oC + n
    oH = oW + 6 * n
    return oGP, oC, oW, oH, oF, oFC, oS, oU, oOUT, oH + 6 * n


@dataclasses.dataclass
class LimitsCfg:
    """What the position loop may ask of the vehicle (errata: real vehicles need them)."""

    max_tilt_deg: float = 35.0
    """Largest commanded tilt of the thrust axis from vertical, degrees."""
    min_vertical_accel: float = 0.2
    """Lower bound on U6 + g as a fraction of g (no free-fall commands)."""
    max_thrust_frac: float = 0.9
    """U_t is capped at this fraction of the airframe's maximum collective thrust."""
    authority_tilt: bool = True
    """Lower the tilt limit to what the airframe's roll/pitch authority can follow
    (:func:`authority_tilt_limit`); never raises it above max_tilt_deg."""
    hold_collective: Literal["auto", "always", "never"] = "auto"
    """Whether the mixer may raise the collective above the command to make room for roll/pitch
    torque: 'auto' holds it when the airframe's mid-range lift is >= 1.5 weights
    (:func:`quad_mj.vehicle.mixer.holds_collective`), 'always' or 'never'."""

    def validate(self, path: str) -> None:
        check(0 < self.max_tilt_deg < 90, f"{path}.max_tilt_deg", f"must be in (0, 90), got {self.max_tilt_deg}")
        check(0 < self.min_vertical_accel <= 1, f"{path}.min_vertical_accel",
              f"must be in (0, 1], got {self.min_vertical_accel}")
        check(0 < self.max_thrust_frac <= 1, f"{path}.max_thrust_frac",
              f"must be in (0, 1], got {self.max_thrust_frac}")


def surface_decel(e: float, alpha: float, beta: float, qr: float) -> float:
    """Angular acceleration needed to stay on the surface s = 0 of Eq (2.9) at error e > 0, rad/s^2.

    On s = 0, e' = -c(e) with c(e) = alpha e + beta e^{q/r}, so e'' = c'(e) c(e).
    """
    c = alpha * e + beta * e**qr
    dc = alpha + beta * qr * e ** (qr - 1.0)
    return c * dc


def authority_tilt_limit(airframe: Airframe, gains: ChannelGains, max_tilt_deg: float,
                         hold: str = "auto") -> float:
    """The tilt limit the attitude loop can follow on this airframe, degrees (<= max_tilt_deg).

    The rule (docs/airframes.md): a commanded tilt step of theta asks the
    attitude loop for surface_decel(theta) to slide along its surface (Eq 2.9). The airframe
    gives A = min(roll, pitch) angular acceleration about hover (:meth:`Airframe.authority`);
    a demand beyond A is met by the mixer driving rotors to opposite limits, which moves the
    collective towards the mid-range thrust (a factor L = max(1, mid-range lift / weight)
    of the weight) behind the altitude loop's back, unless the mixer holds the collective
    (``hold``: as ``LimitsCfg.hold_collective``). So the limit is the largest theta with
    surface_decel(theta) <= A / L (A when the collective is held). The paper's quad
    (A 76.5 rad/s^2, L 1.09, not held) keeps its 35 deg; the Skydio X2 (63.8 rad/s^2, held)
    gets 32.2 deg.
    """
    from quad_mj.vehicle.mixer import holds_collective

    au = airframe.authority()
    held = holds_collective(airframe) if hold == "auto" else hold == "always"
    budget = au.roll_pitch / (1.0 if held else au.lift_factor)
    top = math.radians(max_tilt_deg)
    a, b, qr = gains.alpha, gains.beta, gains.qr
    if surface_decel(top, a, b, qr) <= budget:
        return max_tilt_deg
    lo, hi = 0.0, top  # surface_decel is increasing in e > 0: bisection
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if surface_decel(mid, a, b, qr) <= budget:
            lo = mid
        else:
            hi = mid
    return math.degrees(max(lo, math.radians(1.0)))


def fill_model_and_limits(v: SimpleNamespace, airframe: Airframe, lim: LimitsCfg) -> None:
    """The nominal model and :class:`LimitsCfg` into a baseline's workspace views ``v`` (fields
    ``mass`` kg, ``g`` m/s^2, ``inertia`` (3, 3) kg m^2, ``tan_tilt``, ``min_az`` m/s^2, ``max_ut``
    N): what :func:`limit_tilt` and the thrust cap read (the pid and se3 workspaces)."""
    v.mass[0], v.g[0] = airframe.mass, airframe.gravity
    v.inertia[:] = np.asarray(airframe.inertia, dtype=float)
    v.tan_tilt[0] = math.tan(math.radians(lim.max_tilt_deg))
    v.min_az[0] = lim.min_vertical_accel * airframe.gravity
    v.max_ut[0] = lim.max_thrust_frac * airframe.max_thrust


@njit(inline=True)
def limit_tilt(ax: float, ay: float, az: float, tan_tilt: float, min_az: float) -> tuple[float, float, float, float]:
    """:class:`LimitsCfg` on a commanded acceleration (world, m/s^2, az including g).

    ``az >= min_az`` (no free fall), then ``|(ax, ay)| <= tan_tilt az`` by scaling (ax, ay).
    Returns (ax, ay, az, saturated: 1.0 if a limit acted, else 0.0).
    """
    sat = 0.0
    if az < min_az:
        az = min_az
        sat = 1.0
    hmax = tan_tilt * az
    hn = math.sqrt(ax * ax + ay * ay)
    if hn > hmax:
        k = hmax / hn
        ax *= k
        ay *= k
        sat = 1.0
    return ax, ay, az, sat


@njit(inline=True)
def invert_position(u4: float, u5: float, u6: float, psi: float, m: float, g: float) -> tuple[float, float, float]:
    """Eq (2.5), corrected: virtual accelerations (m/s^2, world z up) -> (U_t N, phi_d, theta_d rad)."""
    az = u6 + g
    ut = m * math.sqrt(u4 * u4 + u5 * u5 + az * az)
    sp, cp = math.sin(psi), math.cos(psi)
    phi = math.asin(max(-1.0, min(1.0, m * (u4 * sp - u5 * cp) / ut)))
    theta = math.atan2(u4 * cp + u5 * sp, az)
    return ut, phi, theta


@njit(inline=True)
def equivalent_control(ws: np.ndarray, wo: int, n: int, i: int, e: float, ed: float, s: float, xd: float,
                       acc_d: float, f_model: float) -> float:
    """u_eq of channel i (acceleration units), by the controller's mode.

    ws[wo:]: the controller's workspace (:class:`Layout`, n centres). MODE_RBF: the
    network's estimate W_i^T h(s, x_kd) (Eq 2.14), then one step of the adaptive law
    (Eq 2.13). MODE_MODEL: the nominal-model u_eq of Eq (2.12) with the bounded singular
    term and the robust term -k sign(s) (the baseline).
    """
    cp = wo + i * NCP
    gp = wo + 6 * NCP
    if ws[gp + G_MODE] == MODE_RBF:
        oGP, oC, oW, oH = offsets(n)[:4]
        return rbf_step(ws, wo + oW, wo + oH, wo + oC, n, i, s, xd, ws[gp + G_RBFK], ws[gp + G_S1], ws[gp + G_S2],
                        ws[cp + ETADT], ws[gp + G_LEAK], ws[gp + G_WMAX2], ws[gp + G_EMOD])
    beta = ws[cp + BETA]
    sing = singular_term(e, ed, beta, ws[cp + QR], ws[gp + G_EPS]) if beta != 0.0 else 0.0  # Eq (2.10), bounded
    bl = ws[cp + BL]
    if bl != 0.0:  # boundary layer (robust option): sign(s) -> sat(s / phi)
        sgn = max(-1.0, min(1.0, s / bl))
    else:
        sgn = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
    return -f_model + acc_d - ws[cp + ALPHA] * ed - sing - ws[cp + KROB] * sgn


@njit(inline=True)
def _channel(ws: np.ndarray, wo: int, n: int, i: int, e: float, ed: float, xd: float, acc_d: float,
             f_model: float, oS: int, oU: int) -> float:
    """One channel of Eqs (2.9), (2.12)/(2.14); u_eq by the controller's mode; the robust options
    (CP columns BL .. LCR, each 0 when off) where they are on."""
    cp = wo + i * NCP
    qr = ws[cp + QR]
    lz = ws[cp + LZ]
    lzk = ws[cp + LZK]
    beta, delta = ws[cp + BETA], ws[cp + DELTA]
    dfa = ws[cp + DFA]
    if dfa != 0.0:  # filtered derivative (robust option): first-order low-pass on e', exact ZOH step
        o = wo + oEDF + i
        ws[o] += dfa * (ed - ws[o])
        ed = ws[o]
    s = ed + ws[cp + ALPHA] * e  # Eq (2.9); the terminal terms only where their gain is not 0
    if beta != 0.0:  # (a pow costs more than the rest of the channel)
        s += beta * sig_lz_k(e, qr, lz, lzk)  # beta sig(e)^{q/r}, boundary layer lz
    ueq = equivalent_control(ws, wo, n, i, e, ed, s, xd, acc_d, f_model)
    u = ueq - ws[cp + LAM] * s  # Eq (2.12) switching term
    if delta != 0.0:
        bl = ws[cp + BL]
        if bl != 0.0:  # boundary layer of the switching term (robust option)
            u -= delta * sig_lz_k(s, qr, bl, ws[cp + BLK])
        else:
            u -= delta * sig_lz_k(s, qr, lz, lzk)  # delta sig(s)^{q/r}
    lcc = ws[cp + LCC]
    if lcc != 0.0:  # lag compensation (robust option): lead (1 + T p) / (1 + r T p) on the command
        o = wo + oLC + i
        ws[o] += lcc * (u - ws[o])
        u = ws[o] + ws[cp + LCR] * (u - ws[o])
    ws[wo + oS + i] = s
    ws[wo + oU + i] = u
    return u


@njit
def cascade_step(st: np.ndarray, so: int, ref: np.ndarray, ro: int, ws: np.ndarray, wo: int, n: int) -> None:
    """One control tick of the cascade.

    st[so:so+20]: the state in :class:`quad_mj.types.State` slot order; ref[ro:ro+12]:
    the reference in :class:`quad_mj.types.RefSample` slot order; ws[wo:]: the
    controller's workspace (:class:`Layout`, n centres). Writes OUT, S, U, W, H, F.
    """
    oGP, oC, oW, oH, oF, oFC, oS, oU, oOUT, _ = offsets(n)
    gp = wo + oGP
    g = ws[gp + G_G]
    x, y, z, vx, vy, vz = st[so + S_X], st[so + S_Y], st[so + S_Z], st[so + S_VX], st[so + S_VY], st[so + S_VZ]
    # ---- position loop: virtual accelerations U4, U5, U6 (Eq 2.4) ----------------------
    u4 = _channel(ws, wo, n, 0, x - ref[ro + R_X], vx - ref[ro + R_VX], ref[ro + R_X], ref[ro + R_AX], 0.0, oS, oU)
    u5 = _channel(ws, wo, n, 1, y - ref[ro + R_Y], vy - ref[ro + R_VY], ref[ro + R_Y], ref[ro + R_AY], 0.0, oS, oU)
    u6 = _channel(ws, wo, n, 2, z - ref[ro + R_Z], vz - ref[ro + R_VZ], ref[ro + R_Z], ref[ro + R_AZ], 0.0, oS, oU)
    # ---- limits, then Eq (2.5) --------------------------------------------------------
    u4, u5, az, sat = limit_tilt(u4, u5, u6 + g, ws[gp + G_TANTILT], ws[gp + G_MINAZ])
    ut, phi_d, theta_d = invert_position(u4, u5, az - g, st[so + S_YAW], ws[gp + G_M], g)
    if ut > ws[gp + G_MAXUT]:
        ut = ws[gp + G_MAXUT]
        sat = 1.0
    # ---- attitude reference and its derivatives (SecondOrderFilter) ---------------------
    f0, f1o = wo + oF, wo + oF + 4
    filter_step(ws, f0, phi_d, ws, wo + oFC)
    filter_step(ws, f1o, theta_d, ws, wo + oFC)
    psi_d = ref[ro + R_YAW]
    # ---- attitude loop: Euler-angle accelerations (Eq 2.3 with b_i = 1/I_i) -------------
    dphi, dth, dpsi = st[so + S_DROLL], st[so + S_DPITCH], st[so + S_DYAW]
    f1 = dth * dpsi * ws[gp + G_A1] - dth * ws[gp + G_GROLL]
    f2 = dphi * dpsi * ws[gp + G_A3] + dphi * ws[gp + G_GPITCH]
    f3 = dth * dphi * ws[gp + G_A5]
    ff = ws[gp + G_ATTFF]  # phi_d'', theta_d'' feed-forward on (1) or off (0)
    u1 = _channel(ws, wo, n, 3, st[so + S_ROLL] - ws[f0 + F_Y], dphi - ws[f0 + F_YD], ws[f0 + F_Y],
                  ff * ws[f0 + F_YDD], f1, oS, oU)
    u2 = _channel(ws, wo, n, 4, st[so + S_PITCH] - ws[f1o + F_Y], dth - ws[f1o + F_YD], ws[f1o + F_Y],
                  ff * ws[f1o + F_YDD], f2, oS, oU)
    ey = math.pi - (math.pi - (st[so + S_YAW] - psi_d)) % (2.0 * math.pi)  # wrapped to (-pi, pi] (errata)
    u3 = _channel(ws, wo, n, 5, ey, dpsi - ref[ro + R_YAW_RATE], psi_d, ref[ro + R_YAW_ACC], f3, oS, oU)
    out = wo + oOUT
    ws[out + O_UT] = ut
    ws[out + O_TX] = ws[gp + G_IX] * u1
    ws[out + O_TY] = ws[gp + G_IY] * u2
    ws[out + O_TZ] = ws[gp + G_IZ] * u3
    ws[out + O_ROLLD] = ws[f0 + F_Y]
    ws[out + O_PITCHD] = ws[f1o + F_Y]
    ws[out + O_YAWD] = psi_d
    ws[out + O_SAT] = sat


@njit
def cascade_tick(st: np.ndarray, so: int, ref: np.ndarray, ro: int, ws: np.ndarray, wo: int) -> None:
    """:func:`cascade_step` with the number of centres read from the workspace (``gp[G_N]``): the
    compiled-controller signature (:mod:`quad_mj.controllers.ticks`)."""
    cascade_step(st, so, ref, ro, ws, wo, int(ws[wo + oGP + G_N]))


class CascadeGFTSM(CompiledController):
    """Position and attitude GFTSM loops; subclasses set ``mode`` and the robust gains.

    ``ws`` is the flat workspace the kernel runs on; ``s``, ``u`` (6,) are the last
    surfaces and channel commands (channel order CHANNELS), ``net`` the RBF networks,
    ``f_roll``/``f_pitch`` the attitude filters, all views into ``ws``.
    """

    mode = MODE_RBF
    workspace = CASCADE_WS
    kernel = cascade_tick

    def __init__(self, airframe: Airframe, cfg: ControllerCfg, dt: float, params: object = None) -> None:
        super().__init__(airframe, cfg, dt, params)
        act = cfg.actuators
        tau = float(airframe.motor_tau.max(initial=0.0))
        delay = act.delay if act.delay is not None else 0.0
        self.lag_plan = lag_plan(tau, delay, cfg.position, cfg.attitude, act)
        """The actuator rule's result (:func:`quad_mj.controllers.lag.lag_plan`): computed once, here."""
        plan = self.lag_plan
        pos_xy, pos_z = scaled_gains(cfg.position, plan.xy), scaled_gains(cfg.position, plan.z)
        att = scaled_gains(cfg.attitude, plan.attitude)
        self.gains = (pos_xy, pos_xy, pos_z, att, att, att)
        """The gains each channel flies with (the config's, unless the rule scaled them), CHANNELS order."""
        ix, iy, iz = airframe.inertia_diag.tolist()
        h = airframe.rotor_inertia * airframe.rotor_speed
        lim = cfg.limits
        gp = self.GP
        gp[G_N] = self.n_centres
        gp[G_MODE] = self.mode
        gp[G_M], gp[G_G] = airframe.mass, airframe.gravity
        gp[G_IX], gp[G_IY], gp[G_IZ] = ix, iy, iz
        # Eq (2.1) constants of the nominal model; gyroscopic coefficients a2 Omega_r, a4 Omega_r
        gp[G_A1], gp[G_A3], gp[G_A5] = (iy - iz) / ix, (iz - ix) / iy, (ix - iy) / iz
        gp[G_GROLL], gp[G_GPITCH] = h / ix, h / iy
        self.max_tilt_deg = lim.max_tilt_deg
        if lim.authority_tilt:
            self.max_tilt_deg = authority_tilt_limit(airframe, att, lim.max_tilt_deg, lim.hold_collective)
        """The tilt limit in force, degrees (the config's, or lower from the airframe's authority)."""
        gp[G_TANTILT] = math.tan(math.radians(self.max_tilt_deg))
        gp[G_MINAZ] = lim.min_vertical_accel * airframe.gravity
        gp[G_MAXUT] = lim.max_thrust_frac * airframe.max_thrust
        gp[G_EPS] = cfg.gftsm.eps
        gp[G_ATTFF] = 1.0 if cfg.gftsm.attitude_feedforward else 0.0
        r = cfg.rbf
        gp[G_RBFK], gp[G_S1], gp[G_S2] = -1.0 / (r.sigma * r.sigma), r.input_scale[0], r.input_scale[1]
        gp[G_LEAK], gp[G_WMAX2] = r.leakage, r.w_max * r.w_max
        gp[G_EMOD] = r.e_modification
        kr = [cfg.gftsm.k_position] * 3 + [cfg.gftsm.k_attitude] * 3
        T = plan.tau + plan.delay  # the lag the lead compensates (robust option)
        for i, gg in enumerate(self.gains):
            lzk = gg.linear_zone ** (gg.qr - 1.0) if gg.linear_zone > 0 else 0.0
            eta_dt = gg.eta * r.eta_scale * dt  # Eq (2.13)'s eta, per tick
            bl = gg.boundary_layer
            blk = bl ** (gg.qr - 1.0) if bl > 0 else 0.0
            dfa = -math.expm1(-gg.derivative_filter * dt) if gg.derivative_filter > 0 else 0.0
            lcc = lcr = 0.0
            if act.lag_compensation and T > 0 and i >= 2:  # z and attitude drive the motors
                tf = act.lead_ratio * T
                lcc, lcr = -math.expm1(-dt / tf), 1.0 / act.lead_ratio
            self.CP[i] = (gg.alpha, gg.beta, gg.qr, gg.lam, gg.delta, eta_dt, gg.linear_zone, lzk, kr[i],
                          bl, blk, dfa, lcc, lcr)

    def make_layout(self) -> Layout:
        self.n_centres = len(self.cfg.rbf.centers)
        """RBF centres per network (the workspace's size parameter n)."""
        return CASCADE_WS.layout(n=self.n_centres)

    def _bound(self) -> None:
        """Views of ``ws``; the RBF networks and the filters on it (they rewrite only constants of the
        config into ws: the centres, the filter coefficients)."""
        super()._bound()
        v, o, ws = self.v, self.layout.offsets, self.ws
        self.CP, self.GP = v.cp, v.gp
        self.s, self.u = v.s, v.u
        self._F = v.f
        self.net = RBFNetwork(self.cfg.rbf, 6, buf=ws, offsets=(o["c"], o["w"], o["h"]))
        self.f_roll = SecondOrderFilter(self.cfg.attitude_filter, self.dt, buf=ws, o=o["f"], ofc=o["fc"])
        self.f_pitch = SecondOrderFilter(self.cfg.attitude_filter, self.dt, buf=ws, o=o["f"] + 4, ofc=o["fc"])

    def reset(self) -> None:
        self._F[:] = 0.0
        self.v.edf[:] = 0.0
        self.v.lc[:] = 0.0
        self.s[:] = 0.0
        self.u[:] = 0.0
        self.net.reset()
        self.OUT[:] = 0.0
        self.ut, self.tx, self.ty, self.tz = self.airframe.weight, 0.0, 0.0, 0.0

    def equivalent(self, i: int, e: float, ed: float, s: float, xd: float, acc_d: float, f_model: float) -> float:
        """u_eq of channel i (acceleration units; see :func:`equivalent_control`).

        e, ed: error and its rate; s: surface value; xd: the channel's reference (the
        RBF input x_kd); acc_d: reference acceleration; f_model: the nominal model's
        drift f_i(x) of Eq (2.3) (0 for positions). For GFTSM-RBF this also adapts.
        """
        return float(equivalent_control(self.ws, 0, self.n_centres, i, e, ed, s, xd, acc_d, f_model))
