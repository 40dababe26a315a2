"""What the viewer's GUI can change (:class:`Settings`) and the configs of the vehicles they mean.

A change of settings never edits a flying Simulation: the app builds new ones from
:func:`vehicle_configs`, the base config with only the changed keys overridden, so the
viewer flies exactly what ``quad-mj run --set KEY=VALUE ...`` would.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

from quad_mj import controllers
from quad_mj.config import Config, load_config
from quad_mj.errors import ConfigError
from quad_mj.plant.sensors import PRESETS
from quad_mj.plant.wind import TURBULENCE_W20, GustCfg

__all__ = ["SPEEDS", "SIDE_BY_SIDE", "TURBULENCE", "SENSOR_PRESETS", "Settings", "vehicle_configs", "check_pair",
           "speed_label"]

#: Speed choices of the GUI: label -> sim seconds per wall second (inf: as fast as it goes).
SPEEDS: dict[str, float] = {
    "0.1x": 0.1, "0.25x": 0.25, "0.5x": 0.5, "1x": 1.0, "2x": 2.0, "5x": 5.0, "10x": 10.0, "max": math.inf,
}
#: Turbulence levels and sensor-noise presets of the GUI (``wind.turbulence``, ``sensors.preset``).
TURBULENCE: tuple[str, ...] = ("none", *TURBULENCE_W20)
SENSOR_PRESETS: tuple[str, ...] = ("none", *PRESETS)
#: The two controllers flown at once in side-by-side mode by default (any two registered ones can be chosen).
SIDE_BY_SIDE: tuple[str, str] = ("gftsm_rbf", "gftsm")


def speed_label(v: float) -> str | None:
    """The GUI label of speed ``v`` (sim s per wall s), None if it is not one of :data:`SPEEDS`."""
    return next((k for k, x in SPEEDS.items() if x == v), None)


@dataclasses.dataclass
class Settings:
    """What the GUI can change; applied by rebuilding the Simulation(s) from the config."""

    controller: str
    trajectory: str
    disturbance: bool
    disturbance_scale: float
    drop_enabled: bool
    drop_time: float
    drop_fraction: float
    side_by_side: bool
    pair: tuple[str, str] = SIDE_BY_SIDE
    """The two controllers of side-by-side mode."""
    wind_speed: float = 0.0
    """Mean wind, m/s (``wind.speed``)."""
    wind_direction: float = 0.0
    """Heading the wind (and a "Gust now" gust) blows toward, deg from +x toward +y (``wind.direction_deg``)."""
    turbulence: str = "none"
    """Dryden level: none, light, moderate, severe (``wind.turbulence``)."""
    drag_body: bool = False
    drag_rotor: bool = False
    motor_tau: float = 0.0
    """Motor time constant, s (``plant.motor_tau``; the GUI shows ms)."""
    sensor_preset: str = "none"
    """none, mocap, onboard (or custom, when the config has it) (``sensors.preset``)."""
    delay_ticks: int = 0
    """Measurement-to-actuation delay, control ticks (``sensors.delay_ticks``)."""
    gusts: tuple[GustCfg, ...] = ()
    """Gusts added by "Gust now", after the config's own ``wind.gusts``."""

    @classmethod
    def of(cls, cfg: Config) -> Settings:
        """The settings ``cfg`` flies (single-vehicle mode)."""
        md, w = cfg.events.mass_drop, cfg.wind
        return cls(cfg.controller.name, cfg.trajectory.kind, bool(cfg.disturbance.enabled),
                   float(cfg.disturbance.scale), bool(md.enabled), float(md.time), float(md.fraction), False,
                   wind_speed=float(w.speed), wind_direction=float(w.direction_deg), turbulence=w.turbulence,
                   drag_body=bool(cfg.drag.body), drag_rotor=bool(cfg.drag.rotor),
                   motor_tau=float(cfg.plant.motor_tau), sensor_preset=cfg.sensors.preset,
                   delay_ticks=int(cfg.sensors.delay_ticks))

    def windy(self, base: Config) -> bool:
        """Does the air move in the flight these settings mean (mean wind, turbulence or a gust)?"""
        return self.wind_speed > 0 or self.turbulence != "none" or bool(self.gusts) or bool(base.wind.gusts)


def check_pair(pair: Sequence[str]) -> None:
    """Raise a one-line ConfigError unless ``pair`` is two different registered controller names."""
    if len(pair) != 2 or pair[0] == pair[1]:
        raise ConfigError(f"side by side: pick two different controllers, got {list(pair)}")
    for n in pair:
        controllers.get_controller(n, "side by side")


def _plant_overrides(base: Config, s: Settings) -> list[tuple[str, Any]]:
    """The overrides of the realistic-plant settings (wind, drag, motors, sensors) ``s`` changes."""
    over: list[tuple[str, Any]] = []
    pairs = (("wind.speed", s.wind_speed, base.wind.speed),
             ("wind.direction_deg", s.wind_direction, base.wind.direction_deg),
             ("wind.turbulence", s.turbulence, base.wind.turbulence),
             ("drag.body", s.drag_body, base.drag.body), ("drag.rotor", s.drag_rotor, base.drag.rotor),
             ("plant.motor_tau", s.motor_tau, base.plant.motor_tau),
             ("sensors.preset", s.sensor_preset, base.sensors.preset),
             ("sensors.delay_ticks", s.delay_ticks, base.sensors.delay_ticks))
    over += [(k, v) for k, v, b in pairs if v != b]
    if base.sensors.preset == "custom" and s.sensor_preset != "custom":  # a preset fixes the levels
        over += [(f"sensors.{k}", 0.0) for k in PRESETS["mocap"]]
    if s.gusts:
        over.append(("wind.gusts", [dataclasses.asdict(g) for g in (*base.wind.gusts, *s.gusts)]))
    return over


def vehicle_configs(base: Config, s: Settings) -> list[tuple[Config, str]]:
    """(config, controller name) of each vehicle ``s`` flies: one, or the pair side by side.

    Only the keys ``s`` changes are overridden; an unchanged vehicle flies ``base`` itself.
    """
    over: list[tuple[str, Any]] = []
    if s.trajectory != base.trajectory.kind:
        over.append(("trajectory.kind", s.trajectory))
    if s.disturbance != base.disturbance.enabled:
        over.append(("disturbance.enabled", s.disturbance))
    if s.disturbance_scale != base.disturbance.scale:
        over.append(("disturbance.scale", s.disturbance_scale))
    md = base.events.mass_drop
    if s.drop_enabled != md.enabled:
        over.append(("events.mass_drop.enabled", s.drop_enabled))
    if s.drop_time != md.time:
        over.append(("events.mass_drop.time", s.drop_time))
    if s.drop_fraction != md.fraction:
        over.append(("events.mass_drop.fraction", s.drop_fraction))
    over += _plant_overrides(base, s)
    names = list(s.pair) if s.side_by_side else [s.controller]
    out = []
    for n in names:
        o = over + ([("controller.name", n)] if n != base.controller.name else [])
        out.append((load_config(data=base.to_dict(), overrides=o) if o else base, n))
    return out
