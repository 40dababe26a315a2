"""Analytic reference trajectories for a quadrotor.

A reference gives, at time t (s), the desired position (m, world frame, z up), velocity
(m/s), acceleration (m/s^2), yaw (rad, about world z), yaw rate (rad/s) and yaw
acceleration (rad/s^2). Every derivative is analytic, not differenced.

Two ways to evaluate:

* :meth:`Reference.sample` writes one :class:`~quad_mj.types.RefSample` in place. It is
  meant for the 1 kHz control loop and uses only scalar :mod:`math`: no arrays, lists,
  tuples or other objects are created per call.
* :meth:`Reference.sample_array` evaluates many times at once with numpy, returning an
  (N, 12) array whose columns follow ``RefSample.__slots__``.

Yaw is returned as computed, *not* wrapped to (-pi, pi] (e.g. the tangent yaw of a circle
grows without bound), so that yaw rate and acceleration are its true derivatives.
Controllers must wrap the yaw *error*.

Kinds (see the config classes for the formulas): ``helix`` (the paper scenario),
``hover``, ``step``, ``circle``, ``figure8`` and ``waypoints`` (minimum-jerk or
minimum-snap polynomial splines through given points).

Modules: :mod:`.configs` (the ``trajectory:`` sections), :mod:`.analytic` (the helix, hover,
step, circle and figure-eight), :mod:`.waypoints` (the splines); here :func:`make_reference`.
"""

from __future__ import annotations

import numpy as np

from quad_mj.references.analytic import Circle, Figure8, Helix, Hover, Reference, Step
from quad_mj.references.configs import (
    REFERENCE_KINDS,
    CircleCfg,
    Figure8Cfg,
    HelixCfg,
    HoverCfg,
    StepCfg,
    TrajectoryCfg,
    WaypointsCfg,
    _check_kind,
)
from quad_mj.references.waypoints import _CLASSES, Waypoints
from quad_mj.types import RefSample

__all__ = [
    "REFERENCE_KINDS",
    "Circle",
    "CircleCfg",
    "Figure8",
    "Figure8Cfg",
    "Helix",
    "HelixCfg",
    "Hover",
    "HoverCfg",
    "Reference",
    "Step",
    "StepCfg",
    "TrajectoryCfg",
    "Waypoints",
    "WaypointsCfg",
    "make_reference",
]


def make_reference(cfg: TrajectoryCfg) -> Reference:
    """The reference selected by ``cfg.kind``, built from its sub-section."""
    _check_kind(cfg.kind, "trajectory.kind")
    ref = _CLASSES[cfg.kind](getattr(cfg, cfg.kind))
    return _Offset(ref, cfg.offset) if any(v != 0 for v in cfg.offset) else ref


class _Offset(Reference):
    """A reference moved by a constant ``offset`` (3,) m, world (``trajectory.offset``)."""

    def __init__(self, inner: Reference, offset: list[float]) -> None:
        self.inner = inner
        self.kind = inner.kind  # type: ignore[misc]
        self.end_time = inner.end_time
        self._dx, self._dy, self._dz = (float(v) for v in offset)

    def sample(self, t: float, out: RefSample) -> RefSample:
        self.inner.sample(t, out)
        out.x += self._dx
        out.y += self._dy
        out.z += self._dz
        return out

    def _fill(self, t: np.ndarray, out: np.ndarray) -> None:
        self.inner._fill(t, out)
        out[:, 0] += self._dx
        out[:, 1] += self._dy
        out[:, 2] += self._dz
