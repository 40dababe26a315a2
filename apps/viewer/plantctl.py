"""The viewer's realistic-plant actions (:class:`PlantActions`, part of :class:`~.app.ViewerApp`).

Wind speed and direction, turbulence level, body and rotor drag, the motor time constant,
the sensor-noise preset and delay (``wind:``, ``drag:``, ``plant.motor_tau``, ``sensors:``,
see docs/robustness.md) are settings like the Scenario ones: a change rebuilds the
Simulation(s) from the config with that key overridden and resets to t = 0.

"Gust now" does not restart the flight: it adds a ``one_minus_cosine`` gust starting at the
current sim time to every flying Simulation (:meth:`quad_mj.sim.simulation.Simulation.add_gust`),
so the flight goes on exactly as one configured with that gust from the start; the gust is
kept in the settings (a Reset or a later rebuild flies it again at the same time, "Clear
gusts" removes them).

The air acts on the vehicle only through drag (the config refuses wind with both drag parts
off): turning the air on while both are off turns body drag on, and rotor drag too when the
airframe has its coefficient, and says so; turning drag off under wind is refused with the
config's message.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
from typing import TYPE_CHECKING, Any

import mujoco

from quad_mj.errors import ConfigError
from quad_mj.plant.wind import GustCfg

from .settings import Settings

if TYPE_CHECKING:
    from .app import ViewerApp

__all__ = ["PlantActions", "GUST_AMPLITUDE", "GUST_DURATION", "ROTOR_DRAG_NUMERIC"]

ROTOR_DRAG_NUMERIC = "quad_mj/rotor_drag"
"""The MJCF custom numeric holding an airframe's rotor-drag coefficient k_r (s/m; see quad_mj.plant.drag)."""

GUST_AMPLITUDE = 3.0
"""Default peak air speed of a "Gust now" gust, m/s (``GustCfg``'s default)."""
GUST_DURATION = 1.0
"""Default duration of a "Gust now" gust, s (rise and return)."""


class PlantActions:
    """The wind / drag / motor / sensor action helpers of :class:`~.app.ViewerApp` (a mixin: it
    uses the app's ``update_settings``, ``enqueue``, settings and tracks)."""

    def set_wind(self: ViewerApp, speed: float | None = None, direction_deg: float | None = None,
                 turbulence: str | None = None) -> concurrent.futures.Future:
        """Mean wind speed (m/s), the heading it blows toward (deg from +x toward +y) and the Dryden
        turbulence level (none, light, moderate, severe); rebuilds and resets. Turns drag on if
        the air starts moving with both drag parts off."""
        kw: dict[str, Any] = {}
        if speed is not None:
            kw["wind_speed"] = float(speed)
        if direction_deg is not None:
            kw["wind_direction"] = float(direction_deg)
        if turbulence is not None:
            kw["turbulence"] = str(turbulence)
        return self.update_settings(**kw)

    def set_drag(self: ViewerApp, body: bool | None = None, rotor: bool | None = None) -> concurrent.futures.Future:
        """Body drag (MuJoCo's ellipsoid model) and rotor drag on/off (``drag.body``, ``drag.rotor``);
        rebuilds and resets."""
        kw: dict[str, Any] = {}
        if body is not None:
            kw["drag_body"] = bool(body)
        if rotor is not None:
            kw["drag_rotor"] = bool(rotor)
        return self.update_settings(**kw)

    def set_motor_tau(self: ViewerApp, ms: float) -> concurrent.futures.Future:
        """The motors' first-order time constant, ms (0: ideal motors; ``plant.motor_tau`` in s);
        rebuilds (the model is recompiled) and resets."""
        return self.update_settings(motor_tau=round(float(ms), 9) / 1000.0)

    def set_sensors(self: ViewerApp, preset: str | None = None,
                    delay_ticks: int | None = None) -> concurrent.futures.Future:
        """Sensor-noise preset (none, mocap, onboard) and measurement delay in control ticks
        (``sensors.preset``, ``sensors.delay_ticks``); rebuilds and resets."""
        kw: dict[str, Any] = {}
        if preset is not None:
            kw["sensor_preset"] = str(preset)
        if delay_ticks is not None:
            kw["delay_ticks"] = delay_ticks  # the config refuses a non-integer
        return self.update_settings(**kw)

    def gust_now(self: ViewerApp, amplitude: float = GUST_AMPLITUDE, duration: float = GUST_DURATION,
                 direction_deg: float | None = None) -> concurrent.futures.Future:
        """A 1-cosine gust from now: peak ``amplitude`` m/s after ``duration``/2 s, back to calm after
        ``duration`` s, toward ``direction_deg`` (default: the wind direction setting). No restart."""
        return self.enqueue(lambda: self._gust(float(amplitude), float(duration), direction_deg))

    def clear_gusts(self: ViewerApp) -> concurrent.futures.Future:
        """Remove the gusts "Gust now" added (the config's own stay); rebuilds and resets."""
        return self.update_settings(gusts=())

    # ---- bodies (loop thread) ----------------------------------------------------------
    def _gust(self: ViewerApp, amplitude: float, duration: float, direction_deg: float | None) -> None:
        s = self.settings
        if not (s.drag_body or s.drag_rotor):
            raise ConfigError("Gust now: the air acts on the vehicle only through drag: turn on Body drag or "
                              "Rotor drag first (that restarts the flight)")
        live = [tr.sim for tr in self.tracks if tr.sim.status == "running" and not tr.sim.done]
        if not live:
            raise ConfigError("Gust now: the run has ended (Reset to fly again)")
        heading = s.wind_direction if direction_deg is None else float(direction_deg)
        g = GustCfg(time=live[0].time, duration=duration, amplitude=amplitude, direction_deg=heading)
        g.validate("Gust now")
        for sim in live:  # they share the clock
            sim.add_gust(g)
        self._settings = dataclasses.replace(s, gusts=(*s.gusts, g))
        self.panel.sync(self)
        self.message = (f"gust of {amplitude:g} m/s toward {heading:g} deg over {duration:g} s "
                        f"from t = {g.time:.2f} s")

    def air_needs_drag(self: ViewerApp, old: Settings, new: Settings) -> tuple[Settings, str]:
        """``new``, with drag on if the air starts moving while both parts were off (and a notice):
        body drag, and rotor drag too when the airframe has its coefficient k_r."""
        if new.windy(self.cfg) and not (new.drag_body or new.drag_rotor) and not (old.drag_body or old.drag_rotor):
            if self.has_rotor_drag():
                return (dataclasses.replace(new, drag_body=True, drag_rotor=True),
                        "wind acts only through drag: Body drag and Rotor drag turned on")
            return (dataclasses.replace(new, drag_body=True),
                    "wind acts only through drag: Body drag turned on (the airframe has no rotor-drag k_r)")
        return new, ""

    def has_rotor_drag(self: ViewerApp) -> bool:
        """Can rotor drag be on: ``drag.rotor_coef`` set, or the airframe's ``quad_mj/rotor_drag`` numeric?"""
        if self.cfg.drag.rotor_coef is not None:
            return True
        model = self.sims[0].model
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, ROTOR_DRAG_NUMERIC) >= 0
