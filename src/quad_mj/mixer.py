"""The mixer: body wrench (U_t, tau_x, tau_y, tau_z) <-> actuator commands.

``wrench = A @ u`` (the airframe's allocation, Section 2.1 for the paper's quad);
the inverse map is ``u = pinv(A) @ wrench`` (the exact inverse for four rotors, the
least-norm solution for more).

Saturation policy, when ``pinv(A) @ wrench`` leaves ``[lo, hi]``:

1. roll and pitch torque keep their direction and are scaled by the largest factor
   a in [0, 1] for which *some* collective thrust keeps every command in range;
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

from quad_mj.airframe import Airframe
from quad_mj.jit import njit

__all__ = ["Mixer", "mix_kernel"]


@njit
def _interval(base: np.ndarray, v: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[float, float]:
    """The range of scalars k with lo <= base + k v <= hi (a point when it is empty)."""
    kmin, kmax = -np.inf, np.inf
    for i in range(base.shape[0]):
        vi = v[i]
        if abs(vi) < 1e-12:
            continue
        k1, k2 = (lo[i] - base[i]) / vi, (hi[i] - base[i]) / vi
        if vi < 0:
            k1, k2 = k2, k1
        kmin, kmax = max(kmin, k1), min(kmax, k2)
    if kmin > kmax:  # infeasible: take the midpoint of the violated bounds
        kmin = kmax = 0.5 * (kmin + kmax)
    return kmin, kmax


@njit
def _fits(a: float, rp: np.ndarray, vt: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    """Is there a k with lo <= a rp + k vt <= hi?"""
    kmin, kmax = -np.inf, np.inf
    for i in range(rp.shape[0]):
        b = a * rp[i]
        vi = vt[i]
        if abs(vi) < 1e-12:
            if not (lo[i] - 1e-12 <= b <= hi[i] + 1e-12):
                return False
            continue
        k1, k2 = (lo[i] - b) / vi, (hi[i] - b) / vi
        if vi < 0:
            k1, k2 = k2, k1
        kmin, kmax = max(kmin, k1), min(kmax, k2)
    return kmin <= kmax + 1e-12


@njit
def _max_scale(rp: np.ndarray, vt: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """Largest a in [0, 1] such that a rp + k vt fits the box for some k."""
    if _fits(1.0, rp, vt, lo, hi):
        return 1.0
    nu = rp.shape[0]
    positive = True
    for i in range(nu):
        if vt[i] <= 0.0:
            positive = False
    if positive:  # every pair: a (rho_j - rho_i) <= H_j - L_i, rho = rp/vt, H = hi/vt, L = lo/vt
        a = 1.0
        for i in range(nu):
            for j in range(nu):
                coef = rp[j] / vt[j] - rp[i] / vt[i]
                if coef > 1e-15:
                    a = min(a, (hi[j] / vt[j] - lo[i] / vt[i]) / coef)
        return max(0.0, a)
    lo_a, hi_a = 0.0, 1.0  # bisection: monotone in a, the box is convex
    for _ in range(50):
        mid = 0.5 * (lo_a + hi_a)
        if _fits(mid, rp, vt, lo, hi):
            lo_a = mid
        else:
            hi_a = mid
    return lo_a


@njit
def mix_kernel(P: np.ndarray, lo: np.ndarray, hi: np.ndarray, ut: float, tx: float, ty: float, tz: float,
               out: np.ndarray, scratch: np.ndarray) -> bool:
    """Commands for the wrench into ``out`` (nu,); True when the policy had to act.

    P: (nu, 4) pinv of the allocation; lo, hi: (nu,) limits; scratch: (2, nu).
    """
    nu = P.shape[0]
    ok = True
    for i in range(nu):
        f = P[i, 0] * ut + P[i, 1] * tx + P[i, 2] * ty + P[i, 3] * tz
        out[i] = f
        if f < lo[i] or f > hi[i]:
            ok = False
    if ok:
        return False
    rp = scratch[0]
    base = scratch[1]
    for i in range(nu):
        rp[i] = P[i, 1] * tx + P[i, 2] * ty
    vt = P[:, 0]
    vy = P[:, 3]
    a = _max_scale(rp, vt, lo, hi)  # 1. roll and pitch keep their direction
    for i in range(nu):
        base[i] = a * rp[i]
    kmin, kmax = _interval(base, vt, lo, hi)  # 2. then the collective thrust
    k = min(max(ut, kmin), kmax)
    for i in range(nu):
        base[i] += k * vt[i]
    cmin, cmax = _interval(base, vy, lo, hi)  # 3. yaw gets what is left
    c = min(max(tz, cmin), cmax)
    for i in range(nu):
        out[i] = min(max(base[i] + c * vy[i], lo[i]), hi[i])
    return True


class Mixer:
    """Wrench-to-command allocation with prioritized saturation for one airframe."""

    def __init__(self, airframe: Airframe) -> None:
        self.A = airframe.alloc.copy()  # (4, nu)
        self.P = np.ascontiguousarray(np.linalg.pinv(self.A))  # (nu, 4)
        self.lo = airframe.lo.copy()
        self.hi = airframe.hi.copy()
        self.nu = airframe.nu
        self.scratch = np.zeros((2, self.nu))
        self.clipped = False
        self.clip_count = 0

    def mix(self, ut: float, tx: float, ty: float, tz: float, out: np.ndarray) -> bool:
        """Write the commands for wrench (ut N, tx, ty, tz N m) into ``out`` (nu,).

        Returns True when the saturation policy had to act (also in ``clipped``).
        """
        c = bool(mix_kernel(self.P, self.lo, self.hi, ut, tx, ty, tz, out, self.scratch))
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
