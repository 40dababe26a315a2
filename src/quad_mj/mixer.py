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
"""

from __future__ import annotations

import numpy as np

from quad_mj.airframe import Airframe

__all__ = ["Mixer"]


class Mixer:
    """Wrench-to-command allocation with prioritized saturation for one airframe."""

    def __init__(self, airframe: Airframe) -> None:
        self.A = airframe.alloc.copy()  # (4, nu)
        self.P = np.linalg.pinv(self.A)  # (nu, 4)
        self.lo = airframe.lo.copy()
        self.hi = airframe.hi.copy()
        self.nu = airframe.nu
        self._cols = [self.P[:, k].tolist() for k in range(4)]
        self._lo = self.lo.tolist()
        self._hi = self.hi.tolist()
        self._uniform = bool(np.all(self.lo == self.lo[0]) and np.all(self.hi == self.hi[0]))
        self._rng = range(self.nu)
        self.clipped = False
        self.clip_count = 0
        self.applied = np.zeros(4)

    # ---- the hot path -------------------------------------------------------------
    def mix(self, ut: float, tx: float, ty: float, tz: float, out: np.ndarray) -> bool:
        """Write the commands for wrench (ut N, tx, ty, tz N m) into ``out`` (nu,).

        Returns True when the saturation policy had to act (also in ``clipped``).
        """
        c0, c1, c2, c3 = self._cols
        f = [c0[i] * ut + c1[i] * tx + c2[i] * ty + c3[i] * tz for i in self._rng]
        if self._uniform:
            ok = min(f) >= self._lo[0] and max(f) <= self._hi[0]
        else:
            ok = all(self._lo[i] <= f[i] <= self._hi[i] for i in self._rng)
        if ok:
            out[:] = f
            self.clipped = False
            return False
        out[:] = self.saturate(ut, tx, ty, tz)
        self.clipped = True
        self.clip_count += 1
        return True

    # ---- the saturated path (rare; clarity over speed) -----------------------------
    def saturate(self, ut: float, tx: float, ty: float, tz: float) -> np.ndarray:
        """(nu,) commands within limits for the wrench, by the documented priority."""
        P, lo, hi = self.P, self.lo, self.hi
        vt, vy = P[:, 0], P[:, 3]
        rp = P[:, 1] * tx + P[:, 2] * ty
        a = self._max_scale(rp, vt)
        base = a * rp
        kmin, kmax = self._interval(base, vt)
        k = min(max(ut, kmin), kmax)
        base = base + k * vt
        cmin, cmax = self._interval(base, vy)
        c = min(max(tz, cmin), cmax)
        return np.clip(base + c * vy, lo, hi)

    def _interval(self, base: np.ndarray, v: np.ndarray) -> tuple[float, float]:
        """The range of scalars k with lo <= base + k v <= hi (clamped to be non-empty)."""
        kmin, kmax = -np.inf, np.inf
        for b, vi, lo, hi in zip(base, v, self.lo, self.hi):
            if abs(vi) < 1e-12:
                continue
            k1, k2 = (lo - b) / vi, (hi - b) / vi
            if vi < 0:
                k1, k2 = k2, k1
            kmin, kmax = max(kmin, k1), min(kmax, k2)
        if kmin > kmax:  # infeasible: take the midpoint of the violated bounds
            kmin = kmax = 0.5 * (kmin + kmax)
        return float(kmin), float(kmax)

    def _max_scale(self, rp: np.ndarray, vt: np.ndarray) -> float:
        """Largest a in [0, 1] such that a*rp + k*vt fits the box for some k."""
        lo_a, hi_a = 0.0, 1.0
        if self._fits(rp, vt):
            return 1.0
        for _ in range(40):  # bisection: monotone in a, the box is convex
            mid = 0.5 * (lo_a + hi_a)
            if self._fits(mid * rp, vt):
                lo_a = mid
            else:
                hi_a = mid
        return lo_a

    def _fits(self, base: np.ndarray, vt: np.ndarray) -> bool:
        kmin, kmax = -np.inf, np.inf
        for b, vi, lo, hi in zip(base, vt, self.lo, self.hi):
            if abs(vi) < 1e-12:
                if not lo - 1e-12 <= b <= hi + 1e-12:
                    return False
                continue
            k1, k2 = (lo - b) / vi, (hi - b) / vi
            if vi < 0:
                k1, k2 = k2, k1
            kmin, kmax = max(kmin, k1), min(kmax, k2)
        return kmin <= kmax + 1e-12

    # ---- the other way round -------------------------------------------------------
    def wrench(self, commands: np.ndarray) -> np.ndarray:
        """(4,) wrench produced by (nu,) commands, or (N, 4) for (N, nu)."""
        return np.asarray(commands) @ self.A.T
