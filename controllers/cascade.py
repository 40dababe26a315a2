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
(:mod:`quad_mj.simulation`) runs it without leaving compiled code; the classes here
own the workspace and expose it by name.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np

from quad_mj.cfgbase import check
from quad_mj.controllers.base import Controller
from quad_mj.controllers.filters import SecondOrderFilter, filter_step
from quad_mj.controllers.rbf import RBFNetwork, rbf_step
from quad_mj.jit import njit

if TYPE_CHECKING:
    from quad_mj.airframe import Airframe
    from quad_mj.config import ControllerCfg
    from quad_mj.types import RefSample, State

__all__ = ["LimitsCfg", "CascadeGFTSM", "invert_position", "cascade_step", "Layout", "CHANNELS",
           "MODE_RBF", "MODE_MODEL"]

CHANNELS = ("x", "y", "z", "roll", "pitch", "yaw")
MODE_RBF = 0.0
"""u_eq from the RBF networks (GFTSM-RBF)."""
MODE_MODEL = 1.0
"""u_eq from the nominal model plus -k sign(s) (the GFTSM baseline)."""

# per-channel parameter columns of CP (6, NCP)
ALPHA, BETA, QR, LAM, DELTA, ETADT, LZ, LZK, KROB = range(9)
NCP = 9
# global parameters GP (NGP,)
(G_MODE, G_M, G_G, G_IX, G_IY, G_IZ, G_A1, G_A3, G_A5, G_GROLL, G_GPITCH, G_TANTILT, G_MINAZ, G_MAXUT, G_EPS,
 G_RBFK, G_S1, G_S2, G_LEAK, G_WMAX2, G_ATTFF) = range(21)
NGP = 21
# outputs OUT (NOUT,)
O_UT, O_TX, O_TY, O_TZ, O_ROLLD, O_PITCHD, O_YAWD, O_SAT = range(8)
NOUT = 8


class Layout:
    """Offsets of the named arrays inside a controller's flat workspace (n RBF centres).

    CP (6, 9) per-channel gains; GP (20,) globals; C (n,) centres; W, H (6, n) RBF
    weights and last basis; F (2, 4) roll/pitch filter states; FC (8,) filter
    coefficients; S, U (6,) last surfaces and channel commands; OUT (8,) outputs.
    """

    def __init__(self, n: int) -> None:
        self.n = n
        sizes = [("CP", 6 * NCP), ("GP", NGP), ("C", n), ("W", 6 * n), ("H", 6 * n), ("F", 8), ("FC", 8),
                 ("S", 6), ("U", 6), ("OUT", NOUT)]
        self.offsets: dict[str, tuple[int, int]] = {}
        o = 0
        for name, size in sizes:
            self.offsets[name] = (o, size)
            o += size
        self.size = o

    def views(self, ws: np.ndarray) -> dict[str, np.ndarray]:
        shapes = {"CP": (6, NCP), "W": (6, self.n), "H": (6, self.n), "F": (2, 4)}
        out = {}
        for name, (o, size) in self.offsets.items():
            v = ws[o : o + size]
            out[name] = v.reshape(shapes[name]) if name in shapes else v
        return out


@njit
def workspace_views(ws: np.ndarray, n: int) -> tuple:
    """The views of :class:`Layout`, inside compiled code (same offsets)."""
    o = 0
    CP = ws[o : o + 6 * NCP].reshape((6, NCP))
    o += 6 * NCP
    GP = ws[o : o + NGP]
    o += NGP
    C = ws[o : o + n]
    o += n
    W = ws[o : o + 6 * n].reshape((6, n))
    o += 6 * n
    H = ws[o : o + 6 * n].reshape((6, n))
    o += 6 * n
    F = ws[o : o + 8].reshape((2, 4))
    o += 8
    FC = ws[o : o + 8]
    o += 8
    S = ws[o : o + 6]
    o += 6
    U = ws[o : o + 6]
    o += 6
    OUT = ws[o : o + NOUT]
    return CP, GP, C, W, H, F, FC, S, U, OUT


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


@njit
def invert_position(u4: float, u5: float, u6: float, psi: float, m: float, g: float) -> tuple[float, float, float]:
    """Eq (2.5), corrected: virtual accelerations (m/s^2, world z up) -> (U_t N, phi_d, theta_d rad)."""
    az = u6 + g
    ut = m * math.sqrt(u4 * u4 + u5 * u5 + az * az)
    sp, cp = math.sin(psi), math.cos(psi)
    phi = math.asin(max(-1.0, min(1.0, m * (u4 * sp - u5 * cp) / ut)))
    theta = math.atan2(u4 * cp + u5 * sp, az)
    return ut, phi, theta


@njit
def equivalent_control(i: int, e: float, ed: float, s: float, xd: float, acc_d: float, f_model: float,
                       ws: tuple) -> float:
    """u_eq of channel i (acceleration units), by the controller's mode.

    MODE_RBF: the network's estimate W_i^T h(s, x_kd) (Eq 2.14), then one step of the
    adaptive law (Eq 2.13). MODE_MODEL: the nominal-model u_eq of Eq (2.12) with the
    bounded singular term and the robust term -k sign(s) (the baseline).
    """
    CP, GP, C, W, H, F, FC, S, U, OUT = ws
    if GP[G_MODE] == MODE_RBF:
        return rbf_step(W, H, i, s, xd, C, GP[G_RBFK], GP[G_S1], GP[G_S2], CP[i, ETADT], GP[G_LEAK], GP[G_WMAX2])
    qr = CP[i, QR]
    ae = abs(e)
    eps = GP[G_EPS]
    sing = CP[i, BETA] * qr * (ae if ae > eps else eps) ** (qr - 1.0) * ed
    sgn = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
    return -f_model + acc_d - CP[i, ALPHA] * ed - sing - CP[i, KROB] * sgn


@njit
def _equivalent_flat(i: int, e: float, ed: float, s: float, xd: float, acc_d: float, f_model: float,
                     ws_flat: np.ndarray, n: int) -> float:
    return equivalent_control(i, e, ed, s, xd, acc_d, f_model, workspace_views(ws_flat, n))


@njit
def _channel(i: int, e: float, ed: float, xd: float, acc_d: float, f_model: float, ws: tuple) -> float:
    """One channel of Eqs (2.9), (2.12)/(2.14); u_eq by the controller's mode."""
    CP, GP, C, W, H, F, FC, S, U, OUT = ws
    qr = CP[i, QR]
    lz = CP[i, LZ]
    ae = abs(e)
    sg = CP[i, LZK] * e if ae < lz else math.copysign(ae**qr, e)  # sig(e)^{q/r} (boundary layer lz)
    s = ed + CP[i, ALPHA] * e + CP[i, BETA] * sg  # Eq (2.9)
    ueq = equivalent_control(i, e, ed, s, xd, acc_d, f_model, ws)
    as_ = abs(s)
    ss = CP[i, LZK] * s if as_ < lz else math.copysign(as_**qr, s)  # sig(s)^{q/r}
    u = ueq - CP[i, LAM] * s - CP[i, DELTA] * ss  # Eq (2.12) switching term
    S[i] = s
    U[i] = u
    return u


@njit
def cascade_step(st: np.ndarray, ref: np.ndarray, ws_flat: np.ndarray, n: int) -> None:
    """One control tick of the cascade.

    st: (20,) the state in :class:`quad_mj.types.State` slot order; ref: (12,) the
    reference in :class:`quad_mj.types.RefSample` slot order; ws_flat: the
    controller's workspace (:class:`Layout` with n centres). Writes OUT, S, U, W, F.
    """
    ws = workspace_views(ws_flat, n)
    CP, GP, C, W, H, F, FC, S, U, OUT = ws
    g = GP[G_G]
    # ---- position loop: virtual accelerations U4, U5, U6 (Eq 2.4) ----------------------
    u4 = _channel(0, st[1] - ref[0], st[4] - ref[3], ref[0], ref[6], 0.0, ws)
    u5 = _channel(1, st[2] - ref[1], st[5] - ref[4], ref[1], ref[7], 0.0, ws)
    u6 = _channel(2, st[3] - ref[2], st[6] - ref[5], ref[2], ref[8], 0.0, ws)
    # ---- limits, then Eq (2.5) --------------------------------------------------------
    az = u6 + g
    sat = 0.0
    if az < GP[G_MINAZ]:
        az = GP[G_MINAZ]
        sat = 1.0
    hmax = GP[G_TANTILT] * az
    hn = math.sqrt(u4 * u4 + u5 * u5)
    if hn > hmax:
        k = hmax / hn
        u4 *= k
        u5 *= k
        sat = 1.0
    ut, phi_d, theta_d = invert_position(u4, u5, az - g, st[9], GP[G_M], g)
    if ut > GP[G_MAXUT]:
        ut = GP[G_MAXUT]
        sat = 1.0
    # ---- attitude reference and its derivatives (SecondOrderFilter) ---------------------
    filter_step(F[0], phi_d, FC)
    filter_step(F[1], theta_d, FC)
    psi_d = ref[9]
    # ---- attitude loop: Euler-angle accelerations (Eq 2.3 with b_i = 1/I_i) -------------
    dphi, dth, dpsi = st[10], st[11], st[12]
    f1 = dth * dpsi * GP[G_A1] - dth * GP[G_GROLL]
    f2 = dphi * dpsi * GP[G_A3] + dphi * GP[G_GPITCH]
    f3 = dth * dphi * GP[G_A5]
    ff = GP[G_ATTFF]  # phi_d'', theta_d'' feed-forward on (1) or off (0)
    u1 = _channel(3, st[7] - F[0, 0], dphi - F[0, 1], F[0, 0], ff * F[0, 2], f1, ws)
    u2 = _channel(4, st[8] - F[1, 0], dth - F[1, 1], F[1, 0], ff * F[1, 2], f2, ws)
    ey = math.pi - (math.pi - (st[9] - psi_d)) % (2.0 * math.pi)  # wrapped to (-pi, pi] (errata)
    u3 = _channel(5, ey, dpsi - ref[10], psi_d, ref[11], f3, ws)
    OUT[O_UT] = ut
    OUT[O_TX] = GP[G_IX] * u1
    OUT[O_TY] = GP[G_IY] * u2
    OUT[O_TZ] = GP[G_IZ] * u3
    OUT[O_ROLLD] = F[0, 0]
    OUT[O_PITCHD] = F[1, 0]
    OUT[O_YAWD] = psi_d
    OUT[O_SAT] = sat


class CascadeGFTSM(Controller):
    """Position and attitude GFTSM loops; subclasses set ``mode`` and the robust gains.

    ``ws`` is the flat workspace the kernel runs on; ``s``, ``u`` (6,) are the last
    surfaces and channel commands (channel order CHANNELS), ``net`` the RBF networks,
    ``f_roll``/``f_pitch`` the attitude filters, all views into ``ws``.
    """

    mode = MODE_RBF

    def __init__(self, airframe: Airframe, cfg: ControllerCfg, dt: float) -> None:
        super().__init__(airframe, cfg, dt)
        self.layout = Layout(len(cfg.rbf.centers))
        self.bind(np.zeros(self.layout.size))
        v = self.layout.views(self.ws)
        ix, iy, iz = airframe.inertia_diag.tolist()
        h = airframe.rotor_inertia * airframe.rotor_speed
        lim = cfg.limits
        gp = self.GP
        gp[G_MODE] = self.mode
        gp[G_M], gp[G_G] = airframe.mass, airframe.gravity
        gp[G_IX], gp[G_IY], gp[G_IZ] = ix, iy, iz
        # Eq (2.1) constants of the nominal model; gyroscopic coefficients a2 Omega_r, a4 Omega_r
        gp[G_A1], gp[G_A3], gp[G_A5] = (iy - iz) / ix, (iz - ix) / iy, (ix - iy) / iz
        gp[G_GROLL], gp[G_GPITCH] = h / ix, h / iy
        gp[G_TANTILT] = math.tan(math.radians(lim.max_tilt_deg))
        gp[G_MINAZ] = lim.min_vertical_accel * airframe.gravity
        gp[G_MAXUT] = lim.max_thrust_frac * airframe.max_thrust
        gp[G_EPS] = cfg.gftsm.eps
        gp[G_ATTFF] = 1.0 if cfg.gftsm.attitude_feedforward else 0.0
        r = cfg.rbf
        gp[G_RBFK], gp[G_S1], gp[G_S2] = -1.0 / (r.sigma * r.sigma), r.input_scale[0], r.input_scale[1]
        gp[G_LEAK], gp[G_WMAX2] = r.leakage, r.w_max * r.w_max
        kr = [cfg.gftsm.k_position] * 3 + [cfg.gftsm.k_attitude] * 3
        for i, gg in enumerate([cfg.position] * 3 + [cfg.attitude] * 3):
            lzk = gg.linear_zone ** (gg.qr - 1.0) if gg.linear_zone > 0 else 0.0
            self.CP[i] = (gg.alpha, gg.beta, gg.qr, gg.lam, gg.delta, gg.eta * dt, gg.linear_zone, lzk, kr[i])
        v["C"][:] = r.centers
        v["FC"][:] = SecondOrderFilter(cfg.attitude_filter, dt).FC
        self.bind(self.ws)
        self._st = np.zeros(20)
        self._ref = np.zeros(12)
        self.saturated = False

    def bind(self, ws: np.ndarray) -> None:
        """Run on workspace ``ws`` (Layout.size,) from now on (its content is kept as is);
        the batched runner binds each vehicle's controller to a row of one stacked array."""
        self.ws = ws
        v = self.layout.views(ws)
        self.CP, self.GP, self.OUT = v["CP"], v["GP"], v["OUT"]
        self.s, self.u = v["S"], v["U"]
        self._F = v["F"]
        self.net = RBFNetwork(self.cfg.rbf, 6, W=v["W"])
        self.net.H = v["H"]
        fc = v["FC"]
        self.f_roll = SecondOrderFilter.__new__(SecondOrderFilter)
        self.f_roll.F, self.f_roll.FC = v["F"][0], fc
        self.f_pitch = SecondOrderFilter.__new__(SecondOrderFilter)
        self.f_pitch.F, self.f_pitch.FC = v["F"][1], fc

    def reset(self) -> None:
        self._F[:] = 0.0
        self.s[:] = 0.0
        self.u[:] = 0.0
        self.net.reset()
        self.OUT[:] = 0.0
        self.ut, self.tx, self.ty, self.tz = self.airframe.weight, 0.0, 0.0, 0.0

    def update(self, t: float, state: State, ref: RefSample) -> None:
        st = self._st
        for i, k in enumerate(state.__slots__):
            st[i] = getattr(state, k)
        rf = self._ref
        for i, k in enumerate(ref.__slots__):
            rf[i] = getattr(ref, k)
        self.tick(st, rf)

    def equivalent(self, i: int, e: float, ed: float, s: float, xd: float, acc_d: float, f_model: float) -> float:
        """u_eq of channel i (acceleration units; see :func:`equivalent_control`).

        e, ed: error and its rate; s: surface value; xd: the channel's reference (the
        RBF input x_kd); acc_d: reference acceleration; f_model: the nominal model's
        drift f_i(x) of Eq (2.3) (0 for positions). For GFTSM-RBF this also adapts.
        """
        return float(_equivalent_flat(i, e, ed, s, xd, acc_d, f_model, self.ws, self.layout.n))

    def tick(self, st: np.ndarray, ref: np.ndarray) -> None:
        """:meth:`update` on packed arrays: st (20,), ref (12,) in slot order."""
        cascade_step(st, ref, self.ws, self.layout.n)
        self.read_outputs()

    def read_outputs(self) -> None:
        """Copy the kernel's outputs into the attributes of the Controller protocol."""
        (self.ut, self.tx, self.ty, self.tz, self.roll_d, self.pitch_d, self.yaw_d, sat) = self.OUT.tolist()
        self.saturated = sat != 0.0
