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
    """d(t) as configured: ``amplitude`` (scale folded in, 0 when disabled), ``omega`` and
    ``phase`` (6,) each. The plant applies it in the compiled
    :func:`quad_mj.sim.kernels.apply_loads`, from these very numbers."""

    def __init__(self, cfg: DisturbanceCfg) -> None:
        k = cfg.scale if cfg.enabled else 0.0
        self.enabled = cfg.enabled and k > 0 and any(cfg.amplitude)
        self.amplitude = [k * a for a in cfg.amplitude]
        self.omega = list(cfg.omega)
        self.phase = list(cfg.phase)
        self.d = [0.0] * 6
        """The last evaluated d1..d6."""

    def evaluate(self, t: float) -> list[float]:
        """d1..d6 at time t (s), into ``self.d``."""
        d, a, w, p = self.d, self.amplitude, self.omega, self.phase
        sin = math.sin
        for k in range(6):
            d[k] = a[k] * sin(w[k] * t + p[k])
        return d

    def sample_array(self, t: np.ndarray) -> np.ndarray:
        """(N, 6) d1..d6 at times t (N,)."""
        t = np.asarray(t, dtype=float)[:, None]
        return np.asarray(self.amplitude) * np.sin(np.asarray(self.omega) * t + np.asarray(self.phase))
