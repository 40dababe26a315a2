"""The environment's tasks: each episode is one :class:`~quad_mj.config.Config`, drawn from a seed.

A task turns the base config (``configs/paper.yaml`` unless told otherwise, with the user's
overrides) and an episode seed into the episode's config: initial position and yaw, the
reference, the disturbance phases, the mass drop, the episode's length and the box whose
exit ends it. Everything random comes from the episode seed through independent streams
(``numpy.random.SeedSequence(seed).spawn``), one per purpose, so turning on one source of
randomness (sensor noise, say) never changes the draws of another:

====  =====================================================================
0     initial offset (position, yaw)
1     the reference (the random waypoints)
2     disturbance phases
3     mass-drop time
4     sensor noise (:class:`quad_mj.plant.sensors.Sensors`)
5     reserved for wind (:mod:`quad_mj.plant.wind`) once the plant has aerodynamic loads
====  =====================================================================

Tasks (``docs/gym.md`` has the numbers):

* ``hover``: hold ``target`` from a start drawn uniformly within ``init_offset`` of it
  (each axis) and a yaw within ``init_yaw``; no disturbance, no mass drop;
* ``track``: follow a reference (``helix``: the paper's, ``figure8``, or ``waypoints``:
  ``n_waypoints`` random points after the start, a minimum-jerk spline) from a start near
  the reference's first point;
* ``recover``: hold ``target`` under the paper's disturbances d1..d6 (amplitudes and
  frequencies from the config, each phase drawn uniformly in [0, 2 pi)) through a mass
  drop of the config's fraction (30 %) at a time drawn uniformly in ``drop_window``.

No gymnasium here: a task is plain quad-mj (and an episode can be replayed with
``Simulation(cfg)`` or ``quad-mj run`` from its config).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import numbers
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from quad_mj.cfgbase import closest
from quad_mj.config import Config
from quad_mj.errors import ConfigError
from quad_mj.references import Figure8Cfg, HoverCfg, WaypointsCfg, make_reference

__all__ = ["TASKS", "TRACK_REFERENCES", "TaskOptions", "Episode", "draw_episode", "check_choice", "check_number",
           "check_numbers", "check_mapping", "N_STREAMS", "MAX_WAYPOINTS"]

TASKS = ("hover", "track", "recover")
TRACK_REFERENCES = ("helix", "figure8", "waypoints")
N_STREAMS = 6
S_OFFSET, S_REFERENCE, S_DISTURBANCE, S_DROP, S_SENSORS, S_WIND = range(N_STREAMS)

_DEFAULT_DURATION = {"hover": 5.0, "track": 10.0, "recover": 6.0}
_DEFAULT_OFFSET = {"hover": 0.5, "track": 0.1, "recover": 0.1}
_DEFAULT_YAW = {"hover": 0.5, "track": 0.1, "recover": 0.1}
MAX_WAYPOINTS = 100
"""The most random waypoints a track episode may have: each reset solves their minimum-jerk spline as
one dense system of 6 equations per segment (100 take ~0.2 s; 10**7 would need petabytes)."""


def check_choice(value: object, options: tuple[str, ...], key: str) -> str:
    """``value`` if it is one of ``options``, else ConfigError naming ``key`` and the closest option."""
    if isinstance(value, str) and value in options:
        return value
    hint = closest(str(value), list(options))
    extra = f" (did you mean '{hint}'?)" if hint else ""
    raise ConfigError(f"{key}: {value!r} is not one of {', '.join(options)}{extra}")


def _finite(x: object) -> bool:
    """A real number (numpy's too; not a bool) whose float is finite."""
    if not isinstance(x, numbers.Real) or isinstance(x, (bool, np.bool_)):
        return False
    try:
        return math.isfinite(float(x))
    except OverflowError:  # an int beyond float
        return False


def check_number(value: object, key: str, *, low: float | None = None, strict: bool = False, integer: bool = False,
                 unit: str = "") -> Any:
    """``value`` as a finite float (``integer``: an int) >= ``low`` (``strict``: > ``low``), else ConfigError
    naming ``key`` and the value. Numpy scalars are numbers; bools and strings are not."""
    ok = _finite(value) and (not integer or isinstance(value, numbers.Integral))
    x = (int(value) if integer else float(value)) if ok else None  # type: ignore[call-overload]
    if x is None or (low is not None and (x <= low if strict else x < low)):
        bound = "" if low is None else f" {'>' if strict else '>='} {low:g}"
        raise ConfigError(f"{key}: must be {'an integer' if integer else 'a finite number'}{bound}"
                          f"{' ' + unit if unit else ''}, got {value!r}")
    return x


def check_numbers(value: object, key: str, n: int, needs: str) -> tuple[float, ...]:
    """``value`` (a list, tuple or array) as ``n`` finite floats, else ConfigError
    ``"{key}: needs {needs}, got {value!r}"``."""
    items = None
    if isinstance(value, Iterable) and not isinstance(value, (str, bytes)):
        try:
            items = list(value)
        except TypeError:  # a 0-d array
            items = None
    if items is None or len(items) != n or not all(_finite(x) for x in items):
        raise ConfigError(f"{key}: needs {needs}, got {value!r}")
    return tuple(float(x) for x in items)  # type: ignore[arg-type]


def check_mapping(value: object, key: str, what: str) -> dict[Any, Any]:
    """``value`` (a mapping, or None: empty) as a dict, else ConfigError naming ``key``."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ConfigError(f"{key}: expected a dict of {what}, got {value!r}")
    return dict(value)


@dataclasses.dataclass
class TaskOptions:
    """What a task can be told (every field has a task default; ``docs/gym.md``)."""

    task: str = "hover"
    target: tuple[float, float, float] = (0.0, 0.0, 1.0)
    """hover, recover: the point to hold, m (world)."""
    init_offset: float | None = None
    """Largest initial position offset per axis, m (hover 0.5, track and recover 0.1)."""
    init_yaw: float | None = None
    """Largest initial yaw offset, rad (hover 0.5, track and recover 0.1)."""
    duration: float | None = None
    """Episode length, s (hover 5, track 10 or the waypoints' span + 1, recover 6)."""
    reference: str = "helix"
    """track: helix, figure8 or waypoints."""
    n_waypoints: int = 4
    """track/waypoints: random points after the start (1 to :data:`MAX_WAYPOINTS`)."""
    segment_time: float = 2.0
    """track/waypoints: s between waypoints."""
    waypoint_box: tuple[float, float, float, float, float, float] = (-1.0, -1.0, 0.5, 1.0, 1.0, 1.5)
    """track/waypoints: the random points are uniform in this box (min xyz, max xyz), m."""
    disturbance: bool | None = None
    """The config's disturbances d1..d6 with drawn phases (default: only in recover)."""
    drop_window: tuple[float, float] = (1.0, 3.0)
    """recover: the mass drop's time is uniform in this window, s."""
    box_margin: float = 2.0
    """The episode ends (terminated) when the vehicle is farther than this from the box around
    the reference (every axis), m."""

    def validate(self) -> None:
        """Check every option's type and range (ConfigError naming the option and the value) and store
        it as plain Python (floats, ints, tuples), so that a bad option fails here, not in an episode."""
        check_choice(self.task, TASKS, "task")
        check_choice(self.reference, TRACK_REFERENCES, "reference")
        self.target = check_numbers(self.target, "target", 3, "3 finite values [x, y, z] m")  # type: ignore[assignment]
        for k, unit in (("init_offset", "m"), ("init_yaw", "rad")):
            v = getattr(self, k)
            if v is not None:
                v = check_number(v, k, low=0.0, unit=unit)
                if not math.isfinite(2 * v):  # the draw's range [-v, v]
                    raise ConfigError(f"{k}: {v:g} {unit} is too large")
                setattr(self, k, v)
        if self.duration is not None:
            self.duration = check_number(self.duration, "duration", low=0.0, strict=True, unit="s")
        self.n_waypoints = check_number(self.n_waypoints, "n_waypoints", low=1, integer=True)
        if self.n_waypoints > MAX_WAYPOINTS:
            raise ConfigError(f"n_waypoints: at most {MAX_WAYPOINTS} (each reset solves the spline through them), "
                              f"got {self.n_waypoints}")
        self.segment_time = check_number(self.segment_time, "segment_time", low=0.0, strict=True, unit="s")
        if self.disturbance is not None:
            if not isinstance(self.disturbance, (bool, np.bool_)):
                raise ConfigError(f"disturbance: must be True, False or None (the task's default), "
                                  f"got {self.disturbance!r}")
            self.disturbance = bool(self.disturbance)
        needs = "[start, end] s with 0 <= start <= end"
        lo, hi = self.drop_window = check_numbers(self.drop_window, "drop_window", 2, needs)  # type: ignore[assignment]
        if not 0 <= lo <= hi:
            raise ConfigError(f"drop_window: needs {needs}, got {self.drop_window!r}")
        if self.task == "recover" and self.duration is not None and hi >= self.duration:
            raise ConfigError(f"drop_window: ends at {hi:g} s, not before the episode's end ({self.duration:g} s)")
        self.box_margin = check_number(self.box_margin, "box_margin", low=0.0, strict=True, unit="m")
        if not self.box_margin > max(self.init_offset or 0.0, 0.0):
            raise ConfigError(f"box_margin: must exceed init_offset, got {self.box_margin!r}")
        needs = "[xmin, ymin, zmin, xmax, ymax, zmax] m, finite, min <= max"
        wb = self.waypoint_box = check_numbers(self.waypoint_box, "waypoint_box", 6, needs)  # type: ignore[assignment]
        if not all(wb[i] <= wb[i + 3] and math.isfinite(wb[i + 3] - wb[i]) for i in range(3)):
            raise ConfigError(f"waypoint_box: needs {needs}, got {wb!r}")

    def duration_of(self) -> float:
        if self.duration is not None:
            return self.duration
        if self.task == "track" and self.reference == "waypoints":
            return self.n_waypoints * self.segment_time + 1.0
        return _DEFAULT_DURATION[self.task]


@dataclasses.dataclass
class Episode:
    """One drawn episode."""

    cfg: Config
    """The episode's full config (``Simulation(cfg)`` replays it)."""
    seed: int
    """The episode seed (also ``cfg.sim.seed``)."""
    box: np.ndarray
    """(6,) min xyz, max xyz, m: leaving it terminates the episode (also the simulation's box)."""
    drop_time: float | None
    """s, or None without a mass drop."""
    sensor_rng: np.random.Generator
    """The sensor-noise stream."""


def draw_episode(base: Config, opts: TaskOptions, seed: int) -> Episode:
    """The episode of ``opts.task`` for ``seed`` (the base config is not changed)."""
    cfg = copy.deepcopy(base)
    streams = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(N_STREAMS)]
    task = opts.task
    dur = opts.duration_of()
    off = _DEFAULT_OFFSET[task] if opts.init_offset is None else opts.init_offset
    yaw_off = _DEFAULT_YAW[task] if opts.init_yaw is None else opts.init_yaw
    g = streams[S_OFFSET]
    d_pos = g.uniform(-off, off, 3) if off > 0 else np.zeros(3)
    d_yaw = float(g.uniform(-yaw_off, yaw_off)) if yaw_off > 0 else 0.0

    tr = cfg.trajectory
    if task in ("hover", "recover"):
        tr.kind = "hover"
        tr.hover = HoverCfg(position=[float(v) for v in opts.target], yaw=0.0)
    elif opts.reference == "helix":
        tr.kind = "helix"  # the config's helix (the paper's by default)
    elif opts.reference == "figure8":
        tr.kind = "figure8"
        tr.figure8 = copy.deepcopy(base.trajectory.figure8) if base.trajectory.kind == "figure8" else Figure8Cfg()
    else:
        gw = streams[S_REFERENCE]
        wb = np.asarray(opts.waypoint_box, dtype=float)
        start = np.asarray(opts.target, dtype=float)
        pts = [start.tolist()] + gw.uniform(wb[:3], wb[3:], (opts.n_waypoints, 3)).tolist()
        tr.kind = "waypoints"
        tr.waypoints = WaypointsCfg(points=pts, segment_time=opts.segment_time, method="min_jerk")
    ref = make_reference(tr)
    ts = np.linspace(0.0, dur, 201)
    path = ref.sample_array(ts)
    start = path[0, :3]
    s = cfg.sim
    s.duration = dur
    s.initial_position = [float(v) for v in start + d_pos]
    s.initial_yaw = float(path[0, 9] + d_yaw)
    m = opts.box_margin
    box = np.concatenate([path[:, :3].min(axis=0) - m, path[:, :3].max(axis=0) + m])
    s.box_min, s.box_max = box[:3].tolist(), box[3:].tolist()
    s.seed = int(seed)

    dist_on = (task == "recover") if opts.disturbance is None else bool(opts.disturbance)
    phases = streams[S_DISTURBANCE].uniform(0.0, 2.0 * math.pi, 6)
    cfg.disturbance.enabled = dist_on
    if dist_on:
        cfg.disturbance.phase = phases.tolist()
    md = cfg.events.mass_drop
    t_drop = float(streams[S_DROP].uniform(*opts.drop_window))
    if task == "recover":
        if t_drop >= dur:
            raise ConfigError(f"drop_window: ends at {opts.drop_window[1]:g} s, not before the episode's end "
                              f"({dur:g} s)")
        md.enabled, md.time = True, t_drop
    else:
        md.enabled = False
    drop = t_drop if task == "recover" and md.fraction > 0 else None
    return Episode(cfg=cfg, seed=int(seed), box=box, drop_time=drop, sensor_rng=streams[S_SENSORS])
