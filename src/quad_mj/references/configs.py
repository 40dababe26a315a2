"""The ``trajectory:`` config: one section per kind, with its formulas and checks."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal, get_args

from quad_mj.cfgbase import check, closest
from quad_mj.errors import ConfigError
from quad_mj.types import RefSample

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
