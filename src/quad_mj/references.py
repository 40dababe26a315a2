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
"""

from __future__ import annotations

import abc
import math
from bisect import bisect_right
from dataclasses import dataclass, field
from typing import ClassVar, Literal, get_args

import numpy as np

from quad_mj.cfgbase import check, closest
from quad_mj.errors import ConfigError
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

Kind = Literal["helix", "hover", "step", "circle", "figure8", "waypoints"]
REFERENCE_KINDS: tuple[str, ...] = get_args(Kind)
"""Every value of ``trajectory.kind``."""

N_COLUMNS = len(RefSample.__slots__)  # 12
_X, _Y, _Z, _VX, _VY, _VZ, _AX, _AY, _AZ, _YAW, _YAW_RATE, _YAW_ACC = range(N_COLUMNS)


# --------------------------------------------------------------------------- validation helpers


REF_LIMIT = 1e6
"""Largest magnitude of any reference parameter (m, rad, s, rad/s): far beyond any flight, and small
enough that the samples and their derivatives stay finite."""
MIN_SPAN = 1e-6
"""s: the shortest transition or segment time (a quintic's third derivative goes as 1 / T^3)."""


def _check_finite(value: float, path: str) -> None:
    check(math.isfinite(value) and abs(value) <= REF_LIMIT, path,
          f"must be finite and within +-{REF_LIMIT:g}, got {value}")


def _check_span(value: float, path: str, zero_ok: bool = False) -> None:
    _check_finite(value, path)
    check(value >= MIN_SPAN or (zero_ok and value == 0), path,
          f"must be {'0 or ' if zero_ok else ''}>= {MIN_SPAN:g} s, got {value}")


def _check_positive(value: float, path: str) -> None:
    _check_finite(value, path)
    check(value > 0, path, f"must be > 0, got {value}")


def _check_nonnegative(value: float, path: str) -> None:
    _check_finite(value, path)
    check(value >= 0, path, f"must be >= 0, got {value}")


def _check_vector(values: list[float], n: int, path: str, what: str) -> None:
    check(len(values) == n, path, f"expected {n} values {what}, got {len(values)}")
    for i, v in enumerate(values):
        _check_finite(v, f"{path}[{i}]")


# --------------------------------------------------------------------------- configs


@dataclass
class HelixCfg:
    """Helix about a vertical axis, climbing at a constant rate.

    x = cx + r sin(w t),  y = cy - r cos(w t),  z = cz + climb_rate t,
    yaw = yaw_amplitude sin(yaw_omega t).
    The defaults are the paper scenario: x = sin(0.5t), y = 1 - cos(0.5t), z = 0.1t,
    yaw = 0.5 sin(0.5t).
    """

    radius: float = 1.0
    """r: radius, m (>= 0)."""
    omega: float = 0.5
    """w: angular rate about the axis, rad/s (> 0; counter-clockwise seen from above)."""
    center: list[float] = field(default_factory=lambda: [0.0, 1.0, 0.0])
    """[cx, cy, cz]: axis position and height at t = 0, m (world)."""
    climb_rate: float = 0.1
    """Vertical speed, m/s (negative descends)."""
    yaw_amplitude: float = 0.5
    """Amplitude of the yaw oscillation, rad."""
    yaw_omega: float = 0.5
    """Angular frequency of the yaw oscillation, rad/s (>= 0)."""

    def validate(self, path: str) -> None:
        _check_nonnegative(self.radius, f"{path}.radius")
        _check_positive(self.omega, f"{path}.omega")
        _check_vector(self.center, 3, f"{path}.center", "[x, y, z]")
        _check_finite(self.climb_rate, f"{path}.climb_rate")
        _check_finite(self.yaw_amplitude, f"{path}.yaw_amplitude")
        _check_nonnegative(self.yaw_omega, f"{path}.yaw_omega")


@dataclass
class HoverCfg:
    """Constant pose: position and yaw held, all derivatives zero."""

    position: list[float] = field(default_factory=lambda: [0.0, 0.0, 1.0])
    """[x, y, z], m (world)."""
    yaw: float = 0.0
    """rad."""

    def validate(self, path: str) -> None:
        _check_vector(self.position, 3, f"{path}.position", "[x, y, z]")
        _check_finite(self.yaw, f"{path}.yaw")


@dataclass
class StepCfg:
    """Position step from ``start`` to ``end`` beginning at ``time``; yaw constant.

    duration == 0: ideal step, p = start for t < time and p = end from t = time on (zero
    velocity and acceleration everywhere). duration = D > 0: minimum-jerk transition
    p = start + (end - start) (10 s^3 - 15 s^4 + 6 s^5), s = (t - time) / D in [0, 1].
    """

    start: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    """[x, y, z] before the step, m (world)."""
    end: list[float] = field(default_factory=lambda: [1.0, 1.0, 1.0])
    """[x, y, z] after the step, m (world)."""
    time: float = 1.0
    """When the step begins, s."""
    duration: float = 0.0
    """Transition time, s (0 = ideal step; > 0 = smooth quintic)."""
    yaw: float = 0.0
    """rad."""

    def validate(self, path: str) -> None:
        _check_vector(self.start, 3, f"{path}.start", "[x, y, z]")
        _check_vector(self.end, 3, f"{path}.end", "[x, y, z]")
        _check_finite(self.time, f"{path}.time")
        _check_span(self.duration, f"{path}.duration", zero_ok=True)
        _check_finite(self.yaw, f"{path}.yaw")


@dataclass
class CircleCfg:
    """Horizontal circle at constant height.

    x = cx + r cos(w t),  y = cy + r sin(w t),  z = cz.
    yaw_mode "fixed": yaw = ``yaw``. "tangent": yaw = w t + pi/2, the heading of the
    velocity (unwrapped; rate w, acceleration 0).
    """

    radius: float = 1.0
    """r: radius, m (> 0)."""
    omega: float = 0.5
    """w: angular rate, rad/s (> 0; counter-clockwise seen from above)."""
    center: list[float] = field(default_factory=lambda: [0.0, 0.0, 1.0])
    """[cx, cy, cz]: center, m (world)."""
    yaw_mode: Literal["fixed", "tangent"] = "fixed"
    """"fixed" holds ``yaw``; "tangent" points the nose along the velocity."""
    yaw: float = 0.0
    """Yaw for yaw_mode "fixed", rad."""

    def validate(self, path: str) -> None:
        _check_positive(self.radius, f"{path}.radius")
        _check_positive(self.omega, f"{path}.omega")
        _check_vector(self.center, 3, f"{path}.center", "[x, y, z]")
        check(self.yaw_mode in ("fixed", "tangent"), f"{path}.yaw_mode",
              f"must be 'fixed' or 'tangent', got {self.yaw_mode!r}")
        _check_finite(self.yaw, f"{path}.yaw")


@dataclass
class Figure8Cfg:
    """Horizontal figure eight (1:2 Lissajous curve) at constant height; yaw constant.

    x = cx + ax sin(w t),  y = cy + ay sin(2 w t),  z = cz.
    It passes the center at t = 0 heading +x and spans [cx - ax, cx + ax] x [cy - ay, cy + ay].
    """

    amplitude: list[float] = field(default_factory=lambda: [1.0, 0.5])
    """[ax, ay]: half-widths along x and y, m (>= 0)."""
    omega: float = 0.5
    """w: angular rate of the x motion, rad/s (> 0); one loop takes 2 pi / w."""
    center: list[float] = field(default_factory=lambda: [0.0, 0.0, 1.0])
    """[cx, cy, cz]: crossing point, m (world)."""
    yaw: float = 0.0
    """rad."""

    def validate(self, path: str) -> None:
        _check_vector(self.amplitude, 2, f"{path}.amplitude", "[ax, ay]")
        for i, a in enumerate(self.amplitude):
            _check_nonnegative(a, f"{path}.amplitude[{i}]")
        _check_positive(self.omega, f"{path}.omega")
        _check_vector(self.center, 3, f"{path}.center", "[x, y, z]")
        _check_finite(self.yaw, f"{path}.yaw")


@dataclass
class WaypointsCfg:
    """Polynomial spline through waypoints at fixed times, per axis (x, y, z, yaw).

    "min_jerk": piecewise quintic, continuous through the 4th derivative at interior
    waypoints, at rest (zero velocity and acceleration) at the first and last waypoint;
    it minimizes the integral of squared jerk. "min_snap": piecewise 7th order, continuous
    through the 6th derivative, zero velocity, acceleration and jerk at the ends; it
    minimizes the integral of squared snap. The first point is held before t = 0, the
    last after the last time.
    """

    points: list[list[float]] = field(
        default_factory=lambda: [[0.0, 0.0, 0.0], [1.0, 0.0, 1.0], [1.0, 1.0, 1.0], [0.0, 1.0, 1.0]]
    )
    """Waypoints [x, y, z] (m, world) or [x, y, z, yaw] (yaw in rad; then on every point).
    At least 2. Without yaw, yaw is 0."""
    segment_time: float = 2.0
    """Time between consecutive waypoints, s (> 0); used when ``times`` is null."""
    times: list[float] | None = None
    """Arrival time at each waypoint, s: starts at 0, strictly increasing (overrides
    ``segment_time``)."""
    method: Literal["min_jerk", "min_snap"] = "min_jerk"
    """Spline type."""

    def validate(self, path: str) -> None:
        pts = f"{path}.points"
        check(len(self.points) >= 2, pts, f"need at least 2 waypoints, got {len(self.points)}")
        n = len(self.points[0])
        check(n in (3, 4), f"{pts}[0]", f"expected [x, y, z] or [x, y, z, yaw], got {n} values")
        for i, p in enumerate(self.points):
            check(len(p) == n, f"{pts}[{i}]",
                  f"expected {n} values like {path}.points[0], got {len(p)}")
            for j, v in enumerate(p):
                _check_finite(v, f"{pts}[{i}][{j}]")
        _check_span(self.segment_time, f"{path}.segment_time")
        if self.times is not None:
            tp = f"{path}.times"
            check(len(self.times) == len(self.points), tp,
                  f"expected one time per waypoint ({len(self.points)}), got {len(self.times)}")
            for i, t in enumerate(self.times):
                _check_finite(t, f"{tp}[{i}]")
            check(self.times[0] == 0, f"{tp}[0]", f"must be 0, got {self.times[0]}")
            for i in range(1, len(self.times)):
                check(self.times[i] - self.times[i - 1] >= MIN_SPAN, f"{tp}[{i}]",
                      f"must be >= {tp}[{i - 1}] + {MIN_SPAN:g} s = {self.times[i - 1]} + {MIN_SPAN:g}, "
                      f"got {self.times[i]}")
        check(self.method in ("min_jerk", "min_snap"), f"{path}.method",
              f"must be 'min_jerk' or 'min_snap', got {self.method!r}")


@dataclass
class TrajectoryCfg:
    """The ``trajectory`` section: which reference to fly and the parameters of each kind."""

    kind: Kind = "helix"
    """One of REFERENCE_KINDS; selects the sub-section used."""
    helix: HelixCfg = field(default_factory=HelixCfg)
    hover: HoverCfg = field(default_factory=HoverCfg)
    step: StepCfg = field(default_factory=StepCfg)
    circle: CircleCfg = field(default_factory=CircleCfg)
    figure8: Figure8Cfg = field(default_factory=Figure8Cfg)
    waypoints: WaypointsCfg = field(default_factory=WaypointsCfg)
    offset: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    """[dx, dy, dz], m (world): added to every position of the reference (``sim.floor_lift``
    raises dz for a start on the floor)."""

    def validate(self, path: str) -> None:
        _check_kind(self.kind, f"{path}.kind")
        _check_vector(self.offset, 3, f"{path}.offset", "[dx, dy, dz]")
        if self.kind == "waypoints":
            n = len(self.waypoints.points)
            check(n >= 2, f"{path}.waypoints.points", f"need at least 2 waypoints, got {n}")


def _check_kind(kind: str, path: str) -> None:
    if kind not in REFERENCE_KINDS:
        hint = closest(str(kind), list(REFERENCE_KINDS))
        extra = f" (did you mean '{hint}'?)" if hint else ""
        raise ConfigError(f"{path}: {kind!r} is not one of {', '.join(REFERENCE_KINDS)}{extra}")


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


# Waypoint splines are stored per segment as one flat tuple of 4 axes x 21 coefficients in
# local time tau = t - t_k: 8 for position (degree 7, zero-padded for min_jerk), then 7 for
# velocity and 6 for acceleration, lowest power first.
_NP, _NV, _NA = 8, 7, 6
_AXIS_STRIDE = _NP + _NV + _NA


def _h8(c: tuple[float, ...], o: int, t: float) -> float:
    return c[o] + t * (c[o + 1] + t * (c[o + 2] + t * (c[o + 3] + t * (
        c[o + 4] + t * (c[o + 5] + t * (c[o + 6] + t * c[o + 7]))))))


def _h7(c: tuple[float, ...], o: int, t: float) -> float:
    return c[o] + t * (c[o + 1] + t * (c[o + 2] + t * (c[o + 3] + t * (
        c[o + 4] + t * (c[o + 5] + t * c[o + 6])))))


def _h6(c: tuple[float, ...], o: int, t: float) -> float:
    return c[o] + t * (c[o + 1] + t * (c[o + 2] + t * (c[o + 3] + t * (c[o + 4] + t * c[o + 5]))))


def _horner_np(c: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Evaluate rows of coefficients c (N, n), lowest power first, at t (N,) like _h*."""
    r = c[:, -1]
    for i in range(c.shape[1] - 2, -1, -1):
        r = c[:, i] + t * r
    return r


_DENSE_MAX = 1600
"""Spline systems up to this many unknowns (200 min_snap segments) are solved densely, as they
always were (the same bits); larger ones by :func:`_solve_banded`, in time linear in the size."""


def _spline_coefficients(durations: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """Coefficients (M, n, D) in normalized time s in [0, 1] of the piecewise polynomial of
    n coefficients through values (M + 1, D): continuous through derivative n - 2 at
    interior knots, derivatives 1 .. (n - 2) / 2 zero at both ends.

    The rows are ordered segment by segment (its start conditions, its two values, its
    continuity with the next), so the (n M, n M) system is banded: lower bandwidth < 2 n."""
    m = len(durations)
    r = n - 2
    e = r // 2

    def row(k: int, s: float) -> np.ndarray:  # d^k/ds^k of [1, s, ..., s^(n-1)] at s
        return np.array([math.factorial(i) / math.factorial(i - k) * s ** (i - k) if i >= k else 0.0
                         for i in range(n)])

    d0 = [row(k, 0.0) for k in range(r + 1)]
    d1 = [row(k, 1.0) for k in range(r + 1)]
    rows: list[tuple[int, int, np.ndarray]] = []  # (first column, row block)
    b = np.zeros((n * m, values.shape[1]))

    def add(col: int, coeffs: np.ndarray, rhs: np.ndarray | None = None) -> None:
        if rhs is not None:
            b[len(rows)] = rhs
        rows.append((col, coeffs))

    for j in range(m):
        if j == 0:
            for k in range(1, e + 1):
                add(0, d0[k])
        add(j * n, d0[0], values[j])
        add(j * n, d1[0], values[j + 1])
        if j < m - 1:
            ratio = durations[j] / durations[j + 1]
            for k in range(1, r + 1):  # p_j^(k)(T_j) = p_{j+1}^(k)(0), scaled by T_j^k
                add(j * n, np.concatenate([d1[k], -(ratio ** k) * d0[k]]))
        else:
            for k in range(1, e + 1):
                add(j * n, d1[k])
    if n * m <= _DENSE_MAX:
        a = np.zeros((n * m, n * m))
        for i, (c, v) in enumerate(rows):
            a[i, c:c + len(v)] = v
        return np.linalg.solve(a, b).reshape(m, n, values.shape[1])
    return _solve_banded(rows, b).reshape(m, n, values.shape[1])


def _solve_banded(rows: list[tuple[int, np.ndarray]], b: np.ndarray) -> np.ndarray:
    """x (N, D) with A x = b for a banded A given as rows (first column, values) (N rows), b (N, D).

    Gaussian elimination with partial pivoting (LAPACK's gbsv scheme) on the band only:
    O(N l (l + u)) time and O(N (2 l + u)) memory, l and u the lower and upper bandwidths.

    Raises:
      numpy.linalg.LinAlgError: A is singular.
    """
    nr = len(rows)
    lo = max(i - c for i, (c, _) in enumerate(rows))
    up = max(c + len(v) - 1 - i for i, (c, v) in enumerate(rows))
    w = lo + up + 1  # the columns k .. k + lo + up a row can hold at step k (fill from pivoting)
    band = np.zeros((nr + lo + 1, 2 * lo + up + 1))  # row i holds columns i - lo .. i + lo + up
    for i, (c, v) in enumerate(rows):
        band[i, c - i + lo:c - i + lo + len(v)] = v
    rhs = np.zeros((nr + lo + 1, b.shape[1]))
    rhs[:nr] = b
    ut = np.zeros((nr, w))  # row k of U: columns k .. k + lo + up
    span = np.arange(w)
    off = np.arange(lo + 1)
    for k in range(nr):
        idx = (lo - off)[:, None] + span  # rows k .. k + lo, columns k .. k + lo + up
        blk = band[k + off[:, None], idx]
        bb = rhs[k:k + lo + 1].copy()
        p = int(np.argmax(np.abs(blk[:, 0])))
        if blk[p, 0] == 0.0:
            raise np.linalg.LinAlgError("Singular matrix")
        if p:
            blk[[0, p]] = blk[[p, 0]]
            bb[[0, p]] = bb[[p, 0]]
        f = blk[1:, 0] / blk[0, 0]
        blk[1:] -= f[:, None] * blk[0]
        bb[1:] -= f[:, None] * bb[0]
        ut[k] = blk[0]
        band[k + off[:, None], idx] = blk
        rhs[k:k + lo + 1] = bb
    x = np.zeros((nr + w, b.shape[1]))
    for k in range(nr - 1, -1, -1):
        x[k] = (rhs[k] - ut[k, 1:] @ x[k + 1:k + w]) / ut[k, 0]
    return x[:nr]


class Waypoints(Reference):
    """Minimum-jerk (piecewise quintic) or minimum-snap (piecewise 7th-order) spline through
    the waypoints at fixed times, per axis x, y, z and yaw; see :class:`WaypointsCfg`."""

    kind = "waypoints"

    def __init__(self, cfg: WaypointsCfg) -> None:
        cfg.validate("trajectory.waypoints")
        self.cfg = cfg
        pts = [[float(v) for v in p] for p in cfg.points]
        m = len(pts) - 1
        values = np.array([p[:3] + [p[3] if len(p) == 4 else 0.0] for p in pts])  # (M + 1, 4)
        if cfg.times is not None:
            knots = [float(v) for v in cfg.times]
        else:
            knots = [i * float(cfg.segment_time) for i in range(m + 1)]
        durations = np.diff(np.array(knots))
        n = 6 if cfg.method == "min_jerk" else 8
        cs = _spline_coefficients(durations, values, n)  # (M, n, 4), normalized time
        pos = np.zeros((m, 4, _NP))
        pos[:, :, :n] = np.transpose(cs, (0, 2, 1)) / durations[:, None, None] ** np.arange(n)
        powers = np.arange(_NP, dtype=np.float64)
        vel = pos[:, :, 1:] * powers[1:]
        acc = pos[:, :, 2:] * (powers[2:] * powers[1:-1])
        coef = np.concatenate([pos, vel, acc], axis=2).reshape(m, 4 * _AXIS_STRIDE)

        self.knots: tuple[float, ...] = tuple(knots)
        """Arrival time at each waypoint, s."""
        self.end_time = knots[-1]
        self._coef: list[tuple[float, ...]] = [tuple(float(v) for v in row) for row in coef]
        self._coef_np = np.array(self._coef)
        self._knots_np = np.array(knots)
        self._last_seg = m - 1
        self._first = tuple(float(v) for v in values[0])
        self._last = tuple(float(v) for v in values[-1])

    def sample(self, t: float, out: RefSample) -> RefSample:
        if t <= 0.0 or t >= self.end_time:
            p = self._first if t <= 0.0 else self._last
            out.x = p[0]
            out.y = p[1]
            out.z = p[2]
            out.yaw = p[3]
            out.vx = out.vy = out.vz = out.ax = out.ay = out.az = 0.0
            out.yaw_rate = out.yaw_acc = 0.0
            return out
        j = bisect_right(self.knots, t) - 1  # 0 <= j <= M - 1 since 0 < t < end_time
        c = self._coef[j]
        tau = t - self.knots[j]
        out.x = _h8(c, 0, tau)
        out.vx = _h7(c, 8, tau)
        out.ax = _h6(c, 15, tau)
        out.y = _h8(c, 21, tau)
        out.vy = _h7(c, 29, tau)
        out.ay = _h6(c, 36, tau)
        out.z = _h8(c, 42, tau)
        out.vz = _h7(c, 50, tau)
        out.az = _h6(c, 57, tau)
        out.yaw = _h8(c, 63, tau)
        out.yaw_rate = _h7(c, 71, tau)
        out.yaw_acc = _h6(c, 78, tau)
        return out

    def _fill(self, t: np.ndarray, out: np.ndarray) -> None:
        j = np.clip(np.searchsorted(self._knots_np, t, side="right") - 1, 0, self._last_seg)
        tau = t - self._knots_np[j]
        c = self._coef_np[j]
        for axis, (pcol, vcol, acol) in enumerate(((_X, _VX, _AX), (_Y, _VY, _AY), (_Z, _VZ, _AZ),
                                                   (_YAW, _YAW_RATE, _YAW_ACC))):
            o = axis * _AXIS_STRIDE
            out[:, pcol] = _horner_np(c[:, o:o + _NP], tau)
            out[:, vcol] = _horner_np(c[:, o + _NP:o + _NP + _NV], tau)
            out[:, acol] = _horner_np(c[:, o + _NP + _NV:o + _AXIS_STRIDE], tau)
        for mask, p in ((t <= 0.0, self._first), (t >= self.end_time, self._last)):
            out[mask] = 0.0
            out[mask, _X] = p[0]
            out[mask, _Y] = p[1]
            out[mask, _Z] = p[2]
            out[mask, _YAW] = p[3]


_CLASSES: dict[str, type[Reference]] = {
    cls.kind: cls for cls in (Helix, Hover, Step, Circle, Figure8, Waypoints)
}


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
