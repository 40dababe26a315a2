"""The viewer's requests (:class:`Commands`), safe from any thread: each queues one change of
:class:`~.actions.Actions` for the loop thread and returns a Future that completes once it is
applied. The panel's callbacks call these; so do scripts and tests, through
:class:`~.app.ViewerApp`, which is a Commands.
"""

from __future__ import annotations

import concurrent.futures
from collections.abc import Callable, Sequence
from typing import Any

from .actions import GUST_AMPLITUDE, GUST_DURATION, Actions
from .settings import SPEEDS

__all__ = ["Commands"]

Future = concurrent.futures.Future


class Commands:
    """Requests for the loop thread. Subclasses set ``actions`` and implement :meth:`enqueue`."""

    actions: Actions

    def enqueue(self, action: Callable[[], Any]) -> Future:
        """Run ``action()`` on the loop thread between physics chunks; a Future of its result."""
        raise NotImplementedError

    # ---- the flight --------------------------------------------------------------------
    def reset(self) -> Future:
        """Back to t = 0 with the current settings (trails and plots cleared)."""
        return self.enqueue(self.actions.reset_now)

    def pause(self) -> Future:
        return self.enqueue(lambda: self.actions.set_paused(True))

    def resume(self) -> Future:
        return self.enqueue(lambda: self.actions.set_paused(False))

    def toggle_pause(self) -> Future:
        """Pause if flying, resume if paused (decided on the loop thread)."""
        return self.enqueue(lambda: self.actions.set_paused(not self.actions.paused))

    def drop_mass_now(self) -> Future:
        """Remove the configured fraction (``events.mass_drop.fraction``) of every vehicle's mass now."""
        return self.enqueue(self.actions.drop_mass)

    def set_speed(self, x: float | str) -> Future:
        """Speed factor: a number in [0.1, 10] or ``"max"``/``math.inf`` (takes effect without a reset)."""
        v = SPEEDS[x] if isinstance(x, str) else float(x)
        return self.enqueue(lambda: self.actions.set_speed(v))

    def set_loop_at_end(self, on: bool) -> Future:
        """Reset and fly again when the run reaches ``sim.duration`` (or stop there)."""
        return self.enqueue(lambda: self.actions.set_loop_at_end(on))

    def set_view(self, *, follow: bool | None = None, axes: bool | None = None, thrust: bool | None = None) -> Future:
        """Camera follow, body axes and thrust arrows on/off."""
        return self.enqueue(lambda: self.actions.set_view(follow, axes, thrust))

    # ---- the scenario (each rebuilds and resets) --------------------------------------
    def update_settings(self, **changes: Any) -> Future:
        """Change any fields of :class:`~.settings.Settings` at once; rebuilds and resets if the flight changes."""
        return self.enqueue(lambda: self.actions.change(**changes))

    def set_controller(self, name: str) -> Future:
        """Fly controller ``name`` (single-vehicle mode)."""
        return self.update_settings(controller=name)

    def set_trajectory(self, kind: str) -> Future:
        """Fly reference ``kind`` (one of REFERENCE_KINDS, parameters from the config)."""
        return self.update_settings(trajectory=kind)

    def set_disturbance(self, enabled: bool, scale: float | None = None) -> Future:
        """Switch the paper's disturbances d1..d6 and their scale."""
        kw: dict[str, Any] = {"disturbance": bool(enabled)}
        if scale is not None:
            kw["disturbance_scale"] = float(scale)
        return self.update_settings(**kw)

    def set_mass_drop(self, enabled: bool, time_s: float | None = None, fraction: float | None = None) -> Future:
        """The mass drop: the scheduled one on/off, its time (s) and the fraction removed (also
        by "Drop mass now")."""
        kw: dict[str, Any] = {"drop_enabled": bool(enabled)}
        if time_s is not None:
            kw["drop_time"] = float(time_s)
        if fraction is not None:
            kw["drop_fraction"] = float(fraction)
        return self.update_settings(**kw)

    def set_side_by_side(self, on: bool, pair: Sequence[str] | None = None) -> Future:
        """Fly two controllers at once from the same start (``pair``: two different registered
        names, default the last pair, first GFTSM-RBF and GFTSM)."""
        kw: dict[str, Any] = {"side_by_side": bool(on)}
        if pair is not None:
            kw["pair"] = tuple(pair)
        return self.update_settings(**kw)

    def set_side(self, i: int, name: str) -> Future:
        """Controller ``name`` as side ``i`` (0: A, 1: B) of the side-by-side pair."""
        return self.enqueue(lambda: self.actions.set_side(i, name))

    # ---- the plant ---------------------------------------------------------------------
    def set_wind(self, speed: float | None = None, direction_deg: float | None = None,
                 turbulence: str | None = None) -> Future:
        """Mean wind speed (m/s), the heading it blows toward (deg from +x toward +y) and the Dryden
        turbulence level (none, light, moderate, severe). Turns drag on if the air starts moving
        with both drag parts off."""
        kw: dict[str, Any] = {}
        if speed is not None:
            kw["wind_speed"] = float(speed)
        if direction_deg is not None:
            kw["wind_direction"] = float(direction_deg)
        if turbulence is not None:
            kw["turbulence"] = str(turbulence)
        return self.update_settings(**kw)

    def set_drag(self, body: bool | None = None, rotor: bool | None = None) -> Future:
        """Body drag (MuJoCo's ellipsoid model) and rotor drag on/off (``drag.body``, ``drag.rotor``)."""
        kw: dict[str, Any] = {}
        if body is not None:
            kw["drag_body"] = bool(body)
        if rotor is not None:
            kw["drag_rotor"] = bool(rotor)
        return self.update_settings(**kw)

    def set_motor_tau(self, ms: float) -> Future:
        """The motors' first-order time constant, ms (0: ideal motors; ``plant.motor_tau`` in s; the
        model is recompiled)."""
        return self.update_settings(motor_tau=round(float(ms), 9) / 1000.0)

    def set_sensors(self, preset: str | None = None, delay_ticks: int | None = None) -> Future:
        """Sensor-noise preset (none, mocap, onboard) and measurement delay in control ticks
        (``sensors.preset``, ``sensors.delay_ticks``)."""
        kw: dict[str, Any] = {}
        if preset is not None:
            kw["sensor_preset"] = str(preset)
        if delay_ticks is not None:
            kw["delay_ticks"] = delay_ticks  # the config refuses a non-integer
        return self.update_settings(**kw)

    def gust_now(self, amplitude: float = GUST_AMPLITUDE, duration: float = GUST_DURATION,
                 direction_deg: float | None = None) -> Future:
        """A 1-cosine gust from now: peak ``amplitude`` m/s after ``duration``/2 s, back to calm after
        ``duration`` s, toward ``direction_deg`` (default: the wind direction setting). No restart."""
        return self.enqueue(lambda: self.actions.gust(float(amplitude), float(duration), direction_deg))

    def clear_gusts(self) -> Future:
        """Remove the gusts "Gust now" added (the config's own stay)."""
        return self.update_settings(gusts=())
