"""The mixer: body wrench (U_t, tau_x, tau_y, tau_z) <-> actuator commands.

``wrench = A @ u`` (the airframe's allocation, Section 2.1 for the paper's quad);
the inverse map is ``u = pinv(A) @ wrench`` (the exact inverse for four rotors, the
least-norm solution for more).

Saturation policy, when ``pinv(A) @ wrench`` leaves ``[lo, hi]``:

1. roll and pitch torque keep their direction and are scaled by the largest factor
   a in [0, 1] for which *some* collective thrust keeps every command in range (when the
   mixer *holds the collective*, some collective not above the commanded one: an airframe
   whose rotors have far more room above hover than below would otherwise be lifted by
   its own attitude saturation, see :func:`holds_collective`);
2. the collective thrust is then clipped to what remains;
3. the yaw torque gets what is left.

So attitude stabilisation wins over altitude, and altitude over heading, the usual
priority of flight stacks. Each call reports whether it clipped (``clipped``) and the
wrench actually produced (``applied``).

The map and the policy are the compiled kernel :func:`mix_kernel`, which the fused
closed loop calls directly; :class:`Mixer` wraps it.
"""

from __future__ import annotations

import numpy as np

from quad_mj.jit import njit
from quad_mj.vehicle.airframe import Airframe
from quad_mj.workspace import Field, Workspace

__all__ = ["Mixer", "mix_kernel", "mixer_size", "fill_mixer", "holds_collective", "HOLD_LIFT"]


MIXER = Workspace("mixer", [
    Field("P", ("nu", 4), "command units per N, per N m", "pinv of the allocation, row major"),
    Field("lo", ("nu",), "command units", "command lower limits"),
    Field("hi", ("nu",), "command units", "command upper limits"),
    Field("rp", ("nu",), "command units", "scratch: the roll/pitch part of the commands"),
    Field("base", ("nu",), "command units", "scratch: the commands being built"),
    Field("hold", (1,), "-", "1: hold the collective (holds_collective)"),
])
"""The mixer's buffer for nu actuators. Every field's offset is a multiple of nu (the kernels
index P[i, j] at o + M_PCOLS i + j and field f at o + M_f nu; ``tests/unit/test_mixer.py`` checks the
multiples against the layout)."""
M_PCOLS = 4
_unit = MIXER.layout(nu=1).offsets
M_LO, M_HI, M_RP, M_BASE, M_HOLD = (_unit[k] for k in ("lo", "hi", "rp", "base", "hold"))


@njit(inline=True)
def _interval(buf: np.ndarray, o: int, nu: int, ob: int, col: int) -> tuple[float, float]:
    """The range of k with lo <= base + k P[:, col] <= hi (a point when it is empty)."""
    kmin, kmax = -np.inf, np.inf
    for i in range(nu):
        vi = buf[o + M_PCOLS * i + col]
        if abs(vi) < 1e-12:
            continue
        b = buf[ob + i]
        k1, k2 = (buf[o + M_LO * nu + i] - b) / vi, (buf[o + M_HI * nu + i] - b) / vi
        if vi < 0:
            k1, k2 = k2, k1
        kmin, kmax = max(kmin, k1), min(kmax, k2)
    if kmin > kmax:  # infeasible: take the midpoint of the violated bounds
        kmin = kmax = 0.5 * (kmin + kmax)
    return kmin, kmax


@njit(inline=True)
def _fits(buf: np.ndarray, o: int, nu: int, a: float, kcap: float) -> bool:
    """Is there a k <= kcap with lo <= a rp + k P[:, 0] <= hi?"""
    orp = o + M_RP * nu
    kmin, kmax = -np.inf, kcap
    for i in range(nu):
        b = a * buf[orp + i]
        vi = buf[o + M_PCOLS * i]
        lo, hi = buf[o + M_LO * nu + i], buf[o + M_HI * nu + i]
        if abs(vi) < 1e-12:
            if not (lo - 1e-12 <= b <= hi + 1e-12):
                return False
            continue
        k1, k2 = (lo - b) / vi, (hi - b) / vi
        if vi < 0:
            k1, k2 = k2, k1
        kmin, kmax = max(kmin, k1), min(kmax, k2)
    return kmin <= kmax + 1e-12


@njit(inline=True)
def _max_scale(buf: np.ndarray, o: int, nu: int, kcap: float) -> float:
    """Largest a in [0, 1] such that a rp + k P[:, 0] fits the box for some k <= kcap."""
    if _fits(buf, o, nu, 1.0, kcap):
        return 1.0
    orp = o + M_RP * nu
    positive = True
    for i in range(nu):
        if buf[o + M_PCOLS * i] <= 0.0:
            positive = False
    if positive:  # every pair: a (rho_j - rho_i) <= H_j - L_i, rho = rp/vt, H = hi/vt, L = lo/vt
        a = 1.0
        for i in range(nu):
            vi = buf[o + M_PCOLS * i]
            ri, li = buf[orp + i] / vi, buf[o + M_LO * nu + i] / vi
            if ri < -1e-15 and kcap < np.inf:  # and the cap: L_i - a rho_i <= kcap
                a = min(a, (kcap - li) / -ri)
            for j in range(nu):
                vj = buf[o + M_PCOLS * j]
                coef = buf[orp + j] / vj - ri
                if coef > 1e-15:
                    a = min(a, (buf[o + M_HI * nu + j] / vj - li) / coef)
        return max(0.0, a)
    lo_a, hi_a = 0.0, 1.0  # bisection: monotone in a, the box is convex
    for _ in range(50):
        mid = 0.5 * (lo_a + hi_a)
        if _fits(buf, o, nu, mid, kcap):
            lo_a = mid
        else:
            hi_a = mid
    return lo_a


@njit(inline=True)
def mix_kernel(buf: np.ndarray, o: int, nu: int, ut: float, tx: float, ty: float, tz: float, out: np.ndarray,
               oo: int) -> bool:
    """Commands for the wrench into out[oo:oo+nu]; True when the policy had to act."""
    ok = True
    for i in range(nu):
        r = o + M_PCOLS * i
        f = buf[r] * ut + buf[r + 1] * tx + buf[r + 2] * ty + buf[r + 3] * tz
        out[oo + i] = f
        if f < buf[o + M_LO * nu + i] or f > buf[o + M_HI * nu + i]:
            ok = False
    if ok:
        return False
    orp, ob = o + M_RP * nu, o + M_BASE * nu
    for i in range(nu):
        buf[orp + i] = buf[o + M_PCOLS * i + 1] * tx + buf[o + M_PCOLS * i + 2] * ty
    kcap = ut if buf[o + M_HOLD * nu] != 0.0 else np.inf  # holding the collective: no k above the command
    a = _max_scale(buf, o, nu, kcap)  # 1. roll and pitch keep their direction
    for i in range(nu):
        buf[ob + i] = a * buf[orp + i]
    kmin, kmax = _interval(buf, o, nu, ob, 0)  # 2. then the collective thrust
    k = min(max(ut, kmin), kmax)
    for i in range(nu):
        buf[ob + i] += k * buf[o + M_PCOLS * i]
    cmin, cmax = _interval(buf, o, nu, ob, 3)  # 3. yaw gets what is left
    c = min(max(tz, cmin), cmax)
    for i in range(nu):
        f = buf[ob + i] + c * buf[o + M_PCOLS * i + 3]
        out[oo + i] = min(max(f, buf[o + M_LO * nu + i]), buf[o + M_HI * nu + i])
    return True


def mixer_size(nu: int) -> int:
    """Length of a mixer buffer for nu actuators."""
    return MIXER.layout(nu=nu).size


def fill_mixer(buf: np.ndarray, o: int, P: np.ndarray, lo: np.ndarray, hi: np.ndarray, hold: bool = False) -> None:
    """Write P (nu, 4), lo, hi and the hold flag into buf at offset o (the kernels' layout)."""
    nu = P.shape[0]
    buf[o : o + M_LO * nu] = P.reshape(-1)
    buf[o + M_LO * nu : o + M_HI * nu] = lo
    buf[o + M_HI * nu : o + M_RP * nu] = hi
    buf[o + M_HOLD * nu] = 1.0 if hold else 0.0


HOLD_LIFT = 1.5
"""The mixer holds the collective when the airframe's mid-range lift (:class:`Authority`) is at
least this many weights: a saturating roll/pitch demand would otherwise lift it by half its
weight or more (docs/airframes.md)."""


def holds_collective(airframe: Airframe) -> bool:
    """Does the mixer hold the collective for this airframe (mid-range lift >= HOLD_LIFT)?"""
    return airframe.authority().midrange_lift >= HOLD_LIFT


class Mixer:
    """Wrench-to-command allocation with prioritized saturation for one airframe."""

    def __init__(self, airframe: Airframe, hold: str = "auto") -> None:
        self.A = airframe.alloc.copy()  # (4, nu)
        self.P = np.array(airframe.alloc_pinv, order="C")  # (nu, 4), pinv(A) (the airframe's, computed once)
        self.lo = airframe.lo.copy()
        self.hi = airframe.hi.copy()
        self.nu = airframe.nu
        self.hold = holds_collective(airframe) if hold == "auto" else hold == "always"
        """Never raise the collective above the command to make room for roll/pitch torque."""
        self.buf = np.zeros(mixer_size(self.nu))
        fill_mixer(self.buf, 0, self.P, self.lo, self.hi, self.hold)
        self.clipped = False
        self.clip_count = 0

    def mix(self, ut: float, tx: float, ty: float, tz: float, out: np.ndarray) -> bool:
        """Write the commands for wrench (ut N, tx, ty, tz N m) into ``out`` (nu,).

        Returns True when the saturation policy had to act (also in ``clipped``).
        """
        c = bool(mix_kernel(self.buf, 0, self.nu, ut, tx, ty, tz, out, 0))
        self.clipped = c
        self.clip_count += c
        return c

    def saturate(self, ut: float, tx: float, ty: float, tz: float) -> np.ndarray:
        """(nu,) commands within limits for the wrench, by the documented priority."""
        out = np.zeros(self.nu)
        self.mix(ut, tx, ty, tz, out)
        return out

    def wrench(self, commands: np.ndarray) -> np.ndarray:
        """(4,) wrench produced by (nu,) commands, or (N, 4) for (N, nu)."""
        return np.asarray(commands) @ self.A.T
