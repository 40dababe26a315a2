"""The analytic references: the abstract :class:`Reference` and the helix (the paper scenario),
hover, step, circle and figure-eight, each evaluated in scalar math (one sample) or numpy (many)."""

from __future__ import annotations

import abc
import math
from typing import ClassVar

import numpy as np

from quad_mj.references.configs import (
    _AX,
    _AY,
    _AZ,
    _VX,
    _VY,
    _VZ,
    _X,
    _Y,
    _YAW,
    _YAW_ACC,
    _YAW_RATE,
    _Z,
    N_COLUMNS,
    CircleCfg,
    Figure8Cfg,
    HelixCfg,
    HoverCfg,
    StepCfg,
)
from quad_mj.types import RefSample

# --------------------------------------------------------------------------- references


class Reference(abc.ABC):
    """A reference trajectory: position (m, world, z up), yaw (rad) and derivatives at t (s)."""

    kind: ClassVar[str]
    end_time: float
    """Time (s) from which the reference stays constant; ``math.inf`` if it never does."""

    @abc.abstractmethod
    def sample(self, t: float, out: RefSample) -> RefSample:
        """Write all 12 fields of ``out`` for time ``t`` (s) and return ``out``.

        Allocation-free scalar code, safe to call at 1 kHz.
        """

    def sample_array(self, t: np.ndarray) -> np.ndarray:
        """Evaluate at times ``t`` (shape (N,), s): an (N, 12) float64 array whose columns
        are ``RefSample.__slots__`` (x, y, z, vx, vy, vz, ax, ay, az, yaw, yaw_rate,
        yaw_acc). Agrees with :meth:`sample` to rounding."""
        ts = np.asarray(t, dtype=np.float64)
        if ts.ndim != 1:
            raise ValueError(f"sample_array expects a 1-D array of times, got shape {ts.shape}")
        out = np.zeros((ts.shape[0], N_COLUMNS))
        self._fill(ts, out)
        return out

    @abc.abstractmethod
    def _fill(self, t: np.ndarray, out: np.ndarray) -> None:
        """Write the columns of ``out`` (zero-initialised, shape (N, 12)) for times ``t``."""


class Helix(Reference):
    """x = cx + r sin(w t), y = cy - r cos(w t), z = cz + climb t, yaw = A sin(wy t)."""

    kind = "helix"

    def __init__(self, cfg: HelixCfg) -> None:
        cfg.validate("trajectory.helix")
        self.cfg = cfg
        self.end_time = math.inf
        self._r = float(cfg.radius)
        self._w = float(cfg.omega)
        self._rw = self._r * self._w
        self._rw2 = self._rw * self._w
        self._cx, self._cy, self._cz = (float(v) for v in cfg.center)
        self._climb = float(cfg.climb_rate)
        self._ya = float(cfg.yaw_amplitude)
        self._yw = float(cfg.yaw_omega)
        self._yaw1 = self._ya * self._yw
        self._yaw2 = self._yaw1 * self._yw

    def sample(self, t: float, out: RefSample) -> RefSample:
        wt = self._w * t
        s = math.sin(wt)
        c = math.cos(wt)
        out.x = self._cx + self._r * s
        out.y = self._cy - self._r * c
        out.z = self._cz + self._climb * t
        out.vx = self._rw * c
        out.vy = self._rw * s
        out.vz = self._climb
        out.ax = -self._rw2 * s
        out.ay = self._rw2 * c
        out.az = 0.0
        yt = self._yw * t
        ys = math.sin(yt)
        out.yaw = self._ya * ys
        out.yaw_rate = self._yaw1 * math.cos(yt)
        out.yaw_acc = -self._yaw2 * ys
        return out

    def _fill(self, t: np.ndarray, out: np.ndarray) -> None:
        wt = self._w * t
        s = np.sin(wt)
        c = np.cos(wt)
        out[:, _X] = self._cx + self._r * s
        out[:, _Y] = self._cy - self._r * c
        out[:, _Z] = self._cz + self._climb * t
        out[:, _VX] = self._rw * c
        out[:, _VY] = self._rw * s
        out[:, _VZ] = self._climb
        out[:, _AX] = -self._rw2 * s
        out[:, _AY] = self._rw2 * c
        yt = self._yw * t
        ys = np.sin(yt)
        out[:, _YAW] = self._ya * ys
        out[:, _YAW_RATE] = self._yaw1 * np.cos(yt)
        out[:, _YAW_ACC] = -self._yaw2 * ys


class Hover(Reference):
    """p = position, yaw = yaw; all derivatives zero."""

    kind = "hover"

    def __init__(self, cfg: HoverCfg) -> None:
        cfg.validate("trajectory.hover")
        self.cfg = cfg
        self.end_time = 0.0
        self._x, self._y, self._z = (float(v) for v in cfg.position)
        self._yaw = float(cfg.yaw)

    def sample(self, t: float, out: RefSample) -> RefSample:
        out.x = self._x
        out.y = self._y
        out.z = self._z
        out.vx = out.vy = out.vz = 0.0
        out.ax = out.ay = out.az = 0.0
        out.yaw = self._yaw
        out.yaw_rate = out.yaw_acc = 0.0
        return out

    def _fill(self, t: np.ndarray, out: np.ndarray) -> None:
        out[:, _X] = self._x
        out[:, _Y] = self._y
        out[:, _Z] = self._z
        out[:, _YAW] = self._yaw


class Step(Reference):
    """start before ``time``, end after; ideal jump (duration 0) or min-jerk blend
    p = start + (end - start) (10 s^3 - 15 s^4 + 6 s^5), s = (t - time) / duration."""

    kind = "step"

    def __init__(self, cfg: StepCfg) -> None:
        cfg.validate("trajectory.step")
        self.cfg = cfg
        self._t0 = float(cfg.time)
        self._d = float(cfg.duration)
        self.end_time = self._t0 + self._d
        self._x0, self._y0, self._z0 = (float(v) for v in cfg.start)
        self._x1, self._y1, self._z1 = (float(v) for v in cfg.end)
        self._dx = self._x1 - self._x0
        self._dy = self._y1 - self._y0
        self._dz = self._z1 - self._z0
        self._inv_d = 1.0 / self._d if self._d > 0 else 0.0
        self._inv_d2 = self._inv_d * self._inv_d
        self._yaw = float(cfg.yaw)

    def sample(self, t: float, out: RefSample) -> RefSample:
        out.yaw = self._yaw
        out.yaw_rate = out.yaw_acc = 0.0
        if t < self._t0:
            out.x = self._x0
            out.y = self._y0
            out.z = self._z0
            out.vx = out.vy = out.vz = out.ax = out.ay = out.az = 0.0
            return out
        if t >= self.end_time:
            out.x = self._x1
            out.y = self._y1
            out.z = self._z1
            out.vx = out.vy = out.vz = out.ax = out.ay = out.az = 0.0
            return out
        s = (t - self._t0) * self._inv_d
        b = s * s * s * (10.0 + s * (-15.0 + s * 6.0))
        db = s * s * (30.0 + s * (-60.0 + s * 30.0)) * self._inv_d
        ddb = s * (60.0 + s * (-180.0 + s * 120.0)) * self._inv_d2
        out.x = self._x0 + self._dx * b
        out.y = self._y0 + self._dy * b
        out.z = self._z0 + self._dz * b
        out.vx = self._dx * db
        out.vy = self._dy * db
        out.vz = self._dz * db
        out.ax = self._dx * ddb
        out.ay = self._dy * ddb
        out.az = self._dz * ddb
        return out

    def _fill(self, t: np.ndarray, out: np.ndarray) -> None:
        out[:, _YAW] = self._yaw
        s = (t - self._t0) * self._inv_d
        b = s * s * s * (10.0 + s * (-15.0 + s * 6.0))
        db = s * s * (30.0 + s * (-60.0 + s * 30.0)) * self._inv_d
        ddb = s * (60.0 + s * (-180.0 + s * 120.0)) * self._inv_d2
        for col, p0, dp in ((_X, self._x0, self._dx), (_Y, self._y0, self._dy), (_Z, self._z0, self._dz)):
            out[:, col] = p0 + dp * b
            out[:, col + 3] = dp * db
            out[:, col + 6] = dp * ddb
        before = t < self._t0
        after = (t >= self.end_time) & ~before
        out[before, _X:_AZ + 1] = (self._x0, self._y0, self._z0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        out[after, _X:_AZ + 1] = (self._x1, self._y1, self._z1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


class Circle(Reference):
    """x = cx + r cos(w t), y = cy + r sin(w t), z = cz; yaw fixed or w t + pi/2 (tangent)."""

    kind = "circle"

    def __init__(self, cfg: CircleCfg) -> None:
        cfg.validate("trajectory.circle")
        self.cfg = cfg
        self.end_time = math.inf
        self._r = float(cfg.radius)
        self._w = float(cfg.omega)
        self._rw = self._r * self._w
        self._rw2 = self._rw * self._w
        self._cx, self._cy, self._cz = (float(v) for v in cfg.center)
        self._tangent = cfg.yaw_mode == "tangent"
        self._yaw = float(cfg.yaw)

    def sample(self, t: float, out: RefSample) -> RefSample:
        wt = self._w * t
        s = math.sin(wt)
        c = math.cos(wt)
        out.x = self._cx + self._r * c
        out.y = self._cy + self._r * s
        out.z = self._cz
        out.vx = -self._rw * s
        out.vy = self._rw * c
        out.vz = 0.0
        out.ax = -self._rw2 * c
        out.ay = -self._rw2 * s
        out.az = 0.0
        if self._tangent:
            out.yaw = wt + 0.5 * math.pi
            out.yaw_rate = self._w
        else:
            out.yaw = self._yaw
            out.yaw_rate = 0.0
        out.yaw_acc = 0.0
        return out

    def _fill(self, t: np.ndarray, out: np.ndarray) -> None:
        wt = self._w * t
        s = np.sin(wt)
        c = np.cos(wt)
        out[:, _X] = self._cx + self._r * c
        out[:, _Y] = self._cy + self._r * s
        out[:, _Z] = self._cz
        out[:, _VX] = -self._rw * s
        out[:, _VY] = self._rw * c
        out[:, _AX] = -self._rw2 * c
        out[:, _AY] = -self._rw2 * s
        if self._tangent:
            out[:, _YAW] = wt + 0.5 * math.pi
            out[:, _YAW_RATE] = self._w
        else:
            out[:, _YAW] = self._yaw


class Figure8(Reference):
    """x = cx + ax sin(w t), y = cy + ay sin(2 w t), z = cz; yaw constant."""

    kind = "figure8"

    def __init__(self, cfg: Figure8Cfg) -> None:
        cfg.validate("trajectory.figure8")
        self.cfg = cfg
        self.end_time = math.inf
        self._w = float(cfg.omega)
        self._ax, self._ay = (float(v) for v in cfg.amplitude)
        self._ax1 = self._ax * self._w
        self._ax2 = self._ax1 * self._w
        self._ay1 = 2.0 * self._ay * self._w
        self._ay2 = 2.0 * self._ay1 * self._w
        self._cx, self._cy, self._cz = (float(v) for v in cfg.center)
        self._yaw = float(cfg.yaw)

    def sample(self, t: float, out: RefSample) -> RefSample:
        wt = self._w * t
        s1 = math.sin(wt)
        s2 = math.sin(2.0 * wt)
        out.x = self._cx + self._ax * s1
        out.y = self._cy + self._ay * s2
        out.z = self._cz
        out.vx = self._ax1 * math.cos(wt)
        out.vy = self._ay1 * math.cos(2.0 * wt)
        out.vz = 0.0
        out.ax = -self._ax2 * s1
        out.ay = -self._ay2 * s2
        out.az = 0.0
        out.yaw = self._yaw
        out.yaw_rate = out.yaw_acc = 0.0
        return out

    def _fill(self, t: np.ndarray, out: np.ndarray) -> None:
        wt = self._w * t
        s1 = np.sin(wt)
        s2 = np.sin(2.0 * wt)
        out[:, _X] = self._cx + self._ax * s1
        out[:, _Y] = self._cy + self._ay * s2
        out[:, _Z] = self._cz
        out[:, _VX] = self._ax1 * np.cos(wt)
        out[:, _VY] = self._ay1 * np.cos(2.0 * wt)
        out[:, _AX] = -self._ax2 * s1
        out[:, _AY] = -self._ay2 * s2
        out[:, _YAW] = self._yaw
