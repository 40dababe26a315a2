"""The paper's lumped disturbances d1..d6 (Eq 2.2-2.3), applied as physical loads.

d1..d3 are angular accelerations about the body axes (rad/s^2), d4..d6 linear
accelerations along world x, y, z (m/s^2). Each is ``scale * a_k sin(w_k t + p_k)``;
the paper's are d1 = d2 = d3 = 0.2 sin(4t) and d4 = d5 = d6 = 0.06 cos(4t), i.e.
p = pi/2 for d4..d6. They act on the plant, never on the controller, as

* a world force ``m_true * (d4, d5, d6)`` at the CoM (m_true: the current mass, so the
  acceleration stays d after the mass drop), and
* a body torque ``I * (d1, d2, d3)`` rotated to the world frame,

written to ``MjData.xfrc_applied`` of the vehicle body (errata, "Disturbances ... in
MuJoCo"). Eq (2.3) puts z first in its state (x7 = z) while Eq (2.4) makes U4 = x'';
quad-mj orders d4, d5, d6 as x, y, z (the paper's equal amplitudes make it moot).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from quad_mj.cfgbase import check

__all__ = ["DisturbanceCfg", "Disturbance"]


def _six(v: float) -> list[float]:
    return [v] * 6


@dataclasses.dataclass
class DisturbanceCfg:
    """Sinusoidal lumped disturbances, per channel (d1..d6)."""

    enabled: bool = True
    scale: float = 1.0
    """Multiplies every amplitude."""
    amplitude: list[float] = dataclasses.field(default_factory=lambda: [0.2, 0.2, 0.2, 0.06, 0.06, 0.06])
    """a_k: d1..d3 in rad/s^2, d4..d6 in m/s^2."""
    omega: list[float] = dataclasses.field(default_factory=lambda: _six(4.0))
    """w_k, rad/s."""
    phase: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0] + [math.pi / 2] * 3)
    """p_k, rad (pi/2 turns the paper's cos into sin)."""

    def validate(self, path: str) -> None:
        for k in ("amplitude", "omega", "phase"):
            v = getattr(self, k)
            check(len(v) == 6, f"{path}.{k}", f"needs 6 values (d1..d6), got {len(v)}")
            check(all(math.isfinite(x) for x in v), f"{path}.{k}", "values must be finite")
        check(self.scale >= 0, f"{path}.scale", f"must be >= 0, got {self.scale}")


class Disturbance:
    """Evaluates d(t) and writes the loads in place (no allocation per call)."""

    def __init__(self, cfg: DisturbanceCfg, inertia_diag: np.ndarray) -> None:
        k = cfg.scale if cfg.enabled else 0.0
        self.enabled = cfg.enabled and k > 0 and any(cfg.amplitude)
        self._a = [k * a for a in cfg.amplitude]
        self._w = list(cfg.omega)
        self._p = list(cfg.phase)
        self._I = [float(v) for v in inertia_diag]
        self.d = [0.0] * 6
        """The last evaluated d1..d6."""

    def evaluate(self, t: float) -> list[float]:
        """d1..d6 at time t (s), into ``self.d``."""
        d, a, w, p = self.d, self._a, self._w, self._p
        sin = math.sin
        for k in range(6):
            d[k] = a[k] * sin(w[k] * t + p[k])
        return d

    def apply(self, t: float, mass: float, xmat: np.ndarray, xfrc: np.ndarray) -> None:
        """Write the loads for time t into ``xfrc`` (6,): world force, world torque.

        mass: current true mass, kg; xmat: (9,) body rotation (body to world).
        """
        d = self.evaluate(t)
        tx, ty, tz = self._I[0] * d[0], self._I[1] * d[1], self._I[2] * d[2]
        R = xmat
        xfrc[0] = mass * d[3]
        xfrc[1] = mass * d[4]
        xfrc[2] = mass * d[5]
        xfrc[3] = R[0] * tx + R[1] * ty + R[2] * tz
        xfrc[4] = R[3] * tx + R[4] * ty + R[5] * tz
        xfrc[5] = R[6] * tx + R[7] * ty + R[8] * tz

    def sample_array(self, t: np.ndarray) -> np.ndarray:
        """(N, 6) d1..d6 at times t (N,)."""
        t = np.asarray(t, dtype=float)[:, None]
        return np.asarray(self._a) * np.sin(np.asarray(self._w) * t + np.asarray(self._p))
