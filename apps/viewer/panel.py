"""The viewer's control panel (:class:`Panel`): the GUI folders, their callbacks, and showing the settings.

Folders: Simulation (pause, reset, drop mass now, speed, loop at end), Scenario (controller,
trajectory, side by side and its pair, disturbances, the mass drop), Wind & plant (wind speed
and direction, turbulence, gusts, drag, motor time constant, sensor noise and delay), View (follow camera,
body axes, thrust arrows), the read-out, and Plots (filled by :class:`~.plots.Plots`).
Every callback calls one of the app's public action helpers, which only queue the change for
the loop thread; :meth:`Panel.sync` then shows what was applied.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import viser

from quad_mj import controllers
from quad_mj.references import REFERENCE_KINDS

from .actions import GUST_AMPLITUDE, GUST_DURATION
from .settings import SENSOR_PRESETS, SPEEDS, TURBULENCE, speed_label

if TYPE_CHECKING:
    from .actions import Actions
    from .commands import Commands
    from .scene import Scene

__all__ = ["Panel"]


class Panel:
    """The GUI ``gui`` (a viser server's), wired to ``commands`` and showing ``actions``' state.

    Attributes:
      controls: GUI handles by label (``"readout"``: the markdown read-out).
      plot_folder: the "Plots" folder, last in the panel.
    """

    def __init__(self, gui: viser.GuiApi, commands: Commands, actions: Actions) -> None:
        app = actions
        self.gui = gui
        g: dict[str, Any] = {}
        self.controls = g
        with gui.add_folder("Simulation"):
            g["Pause"] = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE, hint="Pause / resume the flight")
            g["Reset"] = gui.add_button("Reset", icon=viser.Icon.REFRESH, hint="Back to t = 0")
            g["Drop mass now"] = gui.add_button(
                "Drop mass now", color="red", hint="Remove events.mass_drop.fraction of the mass now")
            g["Speed"] = gui.add_dropdown("Speed", tuple(SPEEDS), initial_value=speed_label(app.speed) or "1x",
                                          hint="Sim seconds per wall second; max: as fast as it goes")
            g["Loop at end"] = gui.add_checkbox("Loop at end", app.loop_at_end,
                                                hint="Reset and fly again at sim.duration")
        s = app.settings
        with gui.add_folder("Scenario"):
            names = list(controllers.registered())
            if s.controller not in names:
                names.append(s.controller)
            g["Controller"] = gui.add_dropdown("Controller", names, initial_value=s.controller)
            g["Trajectory"] = gui.add_dropdown("Trajectory", REFERENCE_KINDS, initial_value=s.trajectory)
            g["Side by side"] = gui.add_checkbox(
                "Side by side", False, hint="Fly the two controllers below at once from the same start")
            g["Side A"] = gui.add_dropdown("Side A", names, initial_value=s.pair[0])
            g["Side B"] = gui.add_dropdown("Side B", names, initial_value=s.pair[1])
            g["Disturbances"] = gui.add_checkbox("Disturbances", s.disturbance, hint="The paper's d1..d6")
            g["Disturbance scale"] = gui.add_slider("Disturbance scale", 0.0, 3.0, 0.1, s.disturbance_scale)
            g["Scheduled drop"] = gui.add_checkbox("Scheduled drop", s.drop_enabled,
                                                   hint="The timed mass drop of events.mass_drop")
            g["Drop time (s)"] = gui.add_number("Drop time (s)", s.drop_time, min=0.0, step=0.5)
            g["Drop fraction"] = gui.add_slider("Drop fraction", 0.0, 0.9, 0.05, s.drop_fraction,
                                                hint="Fraction of the mass removed by a drop (the paper: 0.3)")
        self._add_plant(app)
        with gui.add_folder("View"):
            g["Follow camera"] = gui.add_checkbox("Follow camera", app.scene.follow)
            g["Body axes"] = gui.add_checkbox("Body axes", app.scene.show_axes)
            g["Thrust arrows"] = gui.add_checkbox("Thrust arrows", app.scene.show_thrust)
        g["readout"] = gui.add_markdown("")
        self.plot_folder = gui.add_folder("Plots")
        self._wire(commands)

    def _add_plant(self, app: Actions) -> None:
        """The "Wind & plant" folder: wind, turbulence, gusts, drag, motor time constant, sensors."""
        gui, g, s = self.gui, self.controls, app.settings
        with gui.add_folder("Wind & plant"):
            g["Wind speed (m/s)"] = gui.add_slider("Wind speed (m/s)", 0.0, max(15.0, s.wind_speed), 0.5,
                                                   s.wind_speed, hint="Mean wind (wind.speed); 0: calm")
            g["Wind direction (deg)"] = gui.add_slider(
                "Wind direction (deg)", min(-180.0, s.wind_direction), max(180.0, s.wind_direction), 5.0,
                s.wind_direction, hint="Heading the wind and the gusts blow toward, from +x toward +y")
            g["Turbulence"] = gui.add_dropdown("Turbulence", TURBULENCE, initial_value=s.turbulence,
                                               hint="Dryden turbulence level (MIL-HDBK-1797, low altitude)")
            g["Gust amplitude (m/s)"] = gui.add_slider("Gust amplitude (m/s)", 0.5, 15.0, 0.5, GUST_AMPLITUDE)
            g["Gust duration (s)"] = gui.add_slider("Gust duration (s)", 0.2, 5.0, 0.1, GUST_DURATION)
            g["Gust now"] = gui.add_button("Gust now", hint="A 1-cosine gust from now, toward the wind direction "
                                           "(no restart)")
            g["Clear gusts"] = gui.add_button("Clear gusts", hint="Remove the added gusts (restarts the flight)")
            g["Body drag"] = gui.add_checkbox("Body drag", s.drag_body, hint="MuJoCo's ellipsoid fluid model "
                                              "(drag.body)")
            g["Rotor drag"] = gui.add_checkbox("Rotor drag", s.drag_rotor, hint="-k_r T v_air in the rotor plane "
                                               "(drag.rotor)")
            g["Motor tau (ms)"] = gui.add_slider("Motor tau (ms)", 0.0, max(100.0, 1000.0 * s.motor_tau), 1.0,
                                                 1000.0 * s.motor_tau, hint="Motor time constant (plant.motor_tau); "
                                                 "0: ideal motors")
            presets = list(SENSOR_PRESETS) + ([s.sensor_preset] if s.sensor_preset not in SENSOR_PRESETS else [])
            g["Sensor noise"] = gui.add_dropdown("Sensor noise", presets, initial_value=s.sensor_preset,
                                                 hint="What the controller sees (sensors.preset)")
            g["Sensor delay (ticks)"] = gui.add_slider("Sensor delay (ticks)", 0, max(50, s.delay_ticks), 1,
                                                       s.delay_ticks, hint="Measurement delay, control ticks")

    def _wire(self, app: Commands) -> None:
        """Each control's callback: one of the commands (they queue, never block)."""
        g = self.controls
        g["Pause"].on_click(lambda _: app.toggle_pause())
        g["Reset"].on_click(lambda _: app.reset())
        g["Drop mass now"].on_click(lambda _: app.drop_mass_now())
        g["Speed"].on_update(lambda e: app.set_speed(e.target.value))
        g["Loop at end"].on_update(lambda e: app.set_loop_at_end(e.target.value))
        g["Controller"].on_update(lambda e: app.set_controller(e.target.value))
        g["Trajectory"].on_update(lambda e: app.set_trajectory(e.target.value))
        g["Side by side"].on_update(lambda e: app.set_side_by_side(e.target.value))
        g["Side A"].on_update(lambda e: app.set_side(0, e.target.value))
        g["Side B"].on_update(lambda e: app.set_side(1, e.target.value))
        g["Disturbances"].on_update(lambda e: app.set_disturbance(e.target.value))
        g["Disturbance scale"].on_update(lambda e: app.update_settings(disturbance_scale=float(e.target.value)))
        g["Scheduled drop"].on_update(lambda e: app.set_mass_drop(e.target.value))
        g["Drop time (s)"].on_update(lambda e: app.update_settings(drop_time=float(e.target.value)))
        g["Drop fraction"].on_update(lambda e: app.update_settings(drop_fraction=float(e.target.value)))
        g["Wind speed (m/s)"].on_update(lambda e: app.set_wind(speed=e.target.value))
        g["Wind direction (deg)"].on_update(lambda e: app.set_wind(direction_deg=e.target.value))
        g["Turbulence"].on_update(lambda e: app.set_wind(turbulence=e.target.value))
        g["Gust now"].on_click(lambda _: app.gust_now(g["Gust amplitude (m/s)"].value, g["Gust duration (s)"].value))
        g["Clear gusts"].on_click(lambda _: app.clear_gusts())
        g["Body drag"].on_update(lambda e: app.set_drag(body=e.target.value))
        g["Rotor drag"].on_update(lambda e: app.set_drag(rotor=e.target.value))
        g["Motor tau (ms)"].on_update(lambda e: app.set_motor_tau(e.target.value))
        g["Sensor noise"].on_update(lambda e: app.set_sensors(preset=e.target.value))
        g["Sensor delay (ticks)"].on_update(lambda e: app.set_sensors(delay_ticks=int(e.target.value)))
        g["Follow camera"].on_update(lambda e: app.set_view(follow=e.target.value))
        g["Body axes"].on_update(lambda e: app.set_view(axes=e.target.value))
        g["Thrust arrows"].on_update(lambda e: app.set_view(thrust=e.target.value))

    def sync(self, app: Actions) -> None:
        """Show the current settings, pause state and speed; unchanged values send nothing."""
        s, g = app.settings, self.controls
        g["Controller"].value = s.controller
        g["Controller"].disabled = s.side_by_side
        g["Trajectory"].value = s.trajectory
        g["Side by side"].value = s.side_by_side
        g["Side A"].value, g["Side B"].value = s.pair
        g["Disturbances"].value = s.disturbance
        g["Disturbance scale"].value = s.disturbance_scale
        g["Scheduled drop"].value = s.drop_enabled
        g["Drop time (s)"].value = s.drop_time
        g["Drop fraction"].value = s.drop_fraction
        g["Wind speed (m/s)"].value = s.wind_speed
        g["Wind direction (deg)"].value = s.wind_direction
        g["Turbulence"].value = s.turbulence
        g["Body drag"].value, g["Rotor drag"].value = s.drag_body, s.drag_rotor
        if abs(g["Motor tau (ms)"].value / 1000.0 - s.motor_tau) > 1e-12:  # (ms <-> s rounding: no echo)
            g["Motor tau (ms)"].value = 1000.0 * s.motor_tau
        g["Sensor noise"].value = s.sensor_preset
        g["Sensor delay (ticks)"].value = s.delay_ticks
        g["Clear gusts"].disabled = not s.gusts
        g["Pause"].label = "Resume" if app.paused else "Pause"
        g["Pause"].icon = viser.Icon.PLAYER_PLAY if app.paused else viser.Icon.PLAYER_PAUSE
        label = speed_label(app.speed)
        if label is not None:
            g["Speed"].value = label

    def show_view(self, scene: Scene) -> None:
        """Show the scene's view toggles."""
        g = self.controls
        g["Follow camera"].value = scene.follow
        g["Body axes"].value = scene.show_axes
        g["Thrust arrows"].value = scene.show_thrust
