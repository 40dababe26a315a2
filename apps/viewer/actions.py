"""The viewer's state and every change to it (:class:`Actions`), run on the loop thread only.

Actions owns what the flight is: the settings (:mod:`.settings`), the flying vehicles
(:class:`~.track.Track`, one per Simulation), pause, speed, the last message. It changes the
scene and the plots it is given and tells whoever listens (the panel, the loop) through the
hooks it is handed: it imports neither. :class:`~.commands.Commands` queues these changes from
any thread; the panel calls Commands, the loop runs the queue.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import mujoco

from quad_mj.analysis.figures import CONTROLLER_COLORS, CONTROLLER_LABELS
from quad_mj.config import Config
from quad_mj.errors import ConfigError, QuadMjError
from quad_mj.plant.wind import GustCfg
from quad_mj.sim.simulation import Simulation

from .plots import Plots
from .scene import Scene
from .settings import Settings, check_pair, vehicle_configs
from .track import SAMPLE_DT, Track

__all__ = ["Actions", "GUST_AMPLITUDE", "GUST_DURATION", "ROTOR_DRAG_NUMERIC"]

ROTOR_DRAG_NUMERIC = "quad_mj/rotor_drag"
"""The MJCF custom numeric holding an airframe's rotor-drag coefficient k_r (s/m; see quad_mj.plant.drag)."""
GUST_AMPLITUDE = 3.0
"""Default peak air speed of a "Gust now" gust, m/s (``GustCfg``'s default)."""
GUST_DURATION = 1.0
"""Default duration of a "Gust now" gust, s (rise and return)."""
_TRAIL_FALLBACK = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd")


def _ignore(*_: Any) -> None:
    pass


class Actions:
    """The flight(s) of one viewer and their changes (loop thread only).

    Args:
      cfg: the run configuration; scene, plots: what the changes redraw (plots may come later,
        before the first :meth:`rebuild`).
      speed, paused, loop_at_end: as :class:`~.app.ViewerApp` takes them.

    Hooks (set by the app after it built the panel and the loop): ``on_settings(actions)`` shows
    the settings, pause and speed; ``on_view(scene)`` the view toggles; ``on_restart(row_stride)``
    tells the loop the flight went back to t = 0 (``row_stride`` log rows per trail sample).
    """

    def __init__(self, cfg: Config, scene: Scene, plots: Plots | None = None, *, speed: float = 1.0,
                 paused: bool = False, loop_at_end: bool = False) -> None:
        self.cfg = cfg
        self.scene = scene
        self.plots: Plots = plots  # type: ignore[assignment]
        """The live charts (the app sets them once the panel made their folder, before :meth:`rebuild`)."""
        self.paused = bool(paused)
        self.speed = float(speed)
        """Speed factor, sim s per wall s (``math.inf``: max)."""
        self.loop_at_end = bool(loop_at_end)
        self.message = ""
        """The last error or notice shown in the GUI (a bad setting, a divergence)."""
        self.settings = Settings.of(cfg)
        """What the GUI can change, as applied now."""
        self.sims: list[Simulation] = []
        self.tracks: list[Track] = []
        """The flying vehicles, one per Simulation of :attr:`sims`."""
        self.on_settings: Callable[[Actions], None] = _ignore
        self.on_view: Callable[[Scene], None] = _ignore
        self.on_restart: Callable[[int], None] = _ignore

    # ---- read-outs ---------------------------------------------------------------------
    @property
    def sim_time(self) -> float:
        """Simulated time of the flight now, s (the furthest of the sims)."""
        return max((s.time for s in self.sims), default=0.0)

    def active(self) -> bool:
        """Not paused and some vehicle still flying."""
        return not self.paused and any(not tr.sim.done for tr in self.tracks)

    @property
    def state(self) -> str:
        """"paused", "done" (every vehicle's run ended) or "flying"."""
        return "paused" if self.paused else ("done" if not self.active() else "flying")

    # ---- changes -----------------------------------------------------------------------
    def reset_now(self) -> None:
        """Back to t = 0 with the current settings (trails and plots cleared)."""
        for tr in self.tracks:
            tr.sim.reset()
        self.message = ""
        self._after_reset()

    def set_paused(self, paused: bool) -> None:
        self.paused = paused
        self.on_settings(self)

    def set_speed(self, v: float) -> None:
        if not (v == math.inf or 0.01 <= v <= 1000.0):
            raise ValueError(f"speed must be in [0.01, 1000] or max, got {v}")
        self.speed = v
        self.on_settings(self)

    def set_loop_at_end(self, on: bool) -> None:
        self.loop_at_end = bool(on)

    def set_view(self, follow: bool | None, axes: bool | None, thrust: bool | None) -> None:
        sc = self.scene
        if follow is not None:
            sc.follow = bool(follow)
        if axes is not None:
            sc.set_axes(self.tracks, bool(axes))
        if thrust is not None:
            sc.set_thrust(self.tracks, bool(thrust))
        self.on_view(sc)
        sc.dirty = True

    def drop_mass(self) -> None:
        """Remove the configured fraction of every flying vehicle's mass now."""
        for tr in self.tracks:
            if tr.sim.status == "running":
                tr.sim.drop_mass()
        self.scene.dirty = True

    def change(self, **kw: Any) -> None:
        """Change fields of :class:`~.settings.Settings`; rebuild and reset if the flight changes
        (on a bad value: the old settings stay, the message says why, the error is raised)."""
        new, notice = self.air_needs_drag(self.settings, dataclasses.replace(self.settings, **kw))
        if new == self.settings:
            return
        if new.pair != self.settings.pair:
            try:
                check_pair(new.pair)
            except ConfigError as e:
                self.message = str(e)
                self.on_settings(self)
                raise
        old = self.settings
        self.settings = new
        if not new.side_by_side and not old.side_by_side and dataclasses.replace(old, pair=new.pair) == new:
            self.on_settings(self)  # only the (unused) pair changed: nothing to rebuild
            return
        try:
            self.rebuild()
        except (QuadMjError, ValueError) as e:
            self.settings = old
            self.message = str(e).removeprefix("--set: ")  # the viewer's own overrides: the key says enough
            self.on_settings(self)
            if isinstance(e, ConfigError):
                raise ConfigError(self.message) from None
            raise
        self.message = notice

    def set_side(self, i: int, name: str) -> None:
        pair = list(self.settings.pair)
        pair[i] = name
        self.change(pair=(pair[0], pair[1]))

    def gust(self, amplitude: float, duration: float, direction_deg: float | None) -> None:
        """A 1-cosine gust from now on every flying vehicle (no restart)."""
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
        self.settings = dataclasses.replace(s, gusts=(*s.gusts, g))
        self.on_settings(self)
        self.message = (f"gust of {amplitude:g} m/s toward {heading:g} deg over {duration:g} s "
                        f"from t = {g.time:.2f} s")

    def air_needs_drag(self, old: Settings, new: Settings) -> tuple[Settings, str]:
        """``new``, with drag on if the air starts moving while both parts were off (and a notice):
        body drag, and rotor drag too when the airframe has its coefficient k_r."""
        if new.windy(self.cfg) and not (new.drag_body or new.drag_rotor) and not (old.drag_body or old.drag_rotor):
            if self.has_rotor_drag():
                return (dataclasses.replace(new, drag_body=True, drag_rotor=True),
                        "wind acts only through drag: Body drag and Rotor drag turned on")
            return (dataclasses.replace(new, drag_body=True),
                    "wind acts only through drag: Body drag turned on (the airframe has no rotor-drag k_r)")
        return new, ""

    def has_rotor_drag(self) -> bool:
        """Can rotor drag be on: ``drag.rotor_coef`` set, or the airframe's ``quad_mj/rotor_drag`` numeric?"""
        if self.cfg.drag.rotor_coef is not None:
            return True
        model = self.sims[0].model
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, ROTOR_DRAG_NUMERIC) >= 0

    # ---- building ----------------------------------------------------------------------
    def rebuild(self) -> None:
        """New Simulation(s) for the current settings; new vehicle nodes, reference, plots."""
        sims = [(Simulation(c), n) for c, n in vehicle_configs(self.cfg, self.settings)]  # raises first
        with self.scene.lock:
            for tr in self.tracks:
                self.scene.remove_track(tr)
            self.tracks = []
            for i, (sim, name) in enumerate(sims):
                color = CONTROLLER_COLORS.get(name, _TRAIL_FALLBACK[i % len(_TRAIL_FALLBACK)])
                tr = Track(i, sim, color, CONTROLLER_LABELS.get(name, name))
                self.scene.add_track(tr)
                self.tracks.append(tr)
            self.sims = [tr.sim for tr in self.tracks]
            self.scene.send_reference(self.tracks[0].sim)
            self.plots.build(self.tracks)
        self.on_settings(self)
        self._after_reset()

    def _after_reset(self) -> None:
        """Clear trails and plot buffers after the sims went back to t = 0."""
        sc = self.tracks[0].sim.cfg.sim
        row_dt = sc.substeps * sc.log_every / sc.physics_hz  # s of sim time per log row
        self.on_restart(max(1, int(round(SAMPLE_DT / row_dt))))
        self.plots.clear()
        with self.scene.lock:
            for tr in self.tracks:
                self.scene.clear_trail(tr)
            self.scene.reset_marker(self.tracks[0].sim)
        self.scene.dirty = True
