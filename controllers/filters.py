"""The filter that differentiates the desired attitude (Eq 2.5's phi_d, theta_d).

The attitude surfaces need phi_d', phi_d'' (Eqs 2.7-2.10), which Eq (2.5) does not
give. quad-mj passes phi_d and theta_d through a critically damped second-order
low-pass

.. math:: \\ddot y = \\omega^2 (u - y) - 2 \\zeta \\omega \\dot y

discretized exactly for a zero-order-held input (stable for any control period), and
uses (y, y', y'') as the attitude reference. Default omega = 100 rad/s, zeta = 1 (a
lag of 2 zeta / omega = 20 ms, well inside the position loop's bandwidth).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from quad_mj.cfgbase import check

__all__ = ["FilterCfg", "SecondOrderFilter", "expm"]


@dataclasses.dataclass
class FilterCfg:
    """The desired-attitude derivative filter."""

    omega: float = 100.0
    """Natural frequency, rad/s."""
    zeta: float = 1.0
    """Damping ratio."""

    def validate(self, path: str) -> None:
        check(self.omega > 0, f"{path}.omega", f"must be > 0, got {self.omega}")
        check(self.zeta > 0, f"{path}.zeta", f"must be > 0, got {self.zeta}")


def expm(M: np.ndarray) -> np.ndarray:
    """Matrix exponential of a small square matrix (scaling and squaring, Taylor 20)."""
    norm = float(np.abs(M).sum(axis=1).max())
    k = max(0, int(np.ceil(np.log2(norm))) + 1) if norm > 0.5 else 0
    A = M / (2.0**k)
    E = np.eye(M.shape[0])
    term = np.eye(M.shape[0])
    for n in range(1, 21):
        term = term @ A / n
        E = E + term
    for _ in range(k):
        E = E @ E
    return E


class SecondOrderFilter:
    """Exact ZOH discretization of the filter above; scalars in, scalars out.

    ``step(u)`` advances one period ``dt`` and returns nothing; read ``y`` (the
    filtered signal), ``yd`` (its rate) and ``ydd`` (its second derivative).
    """

    def __init__(self, cfg: FilterCfg, dt: float) -> None:
        w, z = cfg.omega, cfg.zeta
        A = np.array([[0.0, 1.0, 0.0], [-w * w, -2 * z * w, w * w], [0.0, 0.0, 0.0]])
        E = expm(A * dt)
        (self._a, self._b, self._c), (self._d, self._e, self._f) = E[0].tolist(), E[1].tolist()
        self._w2, self._2zw = w * w, 2 * z * w
        self.y = self.yd = self.ydd = 0.0
        self._primed = False

    def reset(self) -> None:
        self.y = self.yd = self.ydd = 0.0
        self._primed = False

    def step(self, u: float) -> None:
        """Advance by dt with input u held; the first call starts at rest at u."""
        if not self._primed:
            self.y, self.yd, self._primed = u, 0.0, True
        y, yd = self.y, self.yd
        self.y = self._a * y + self._b * yd + self._c * u
        self.yd = self._d * y + self._e * yd + self._f * u
        self.ydd = self._w2 * (u - self.y) - self._2zw * self.yd
