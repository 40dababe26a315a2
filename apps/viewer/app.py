"""The viewer app (:class:`ViewerApp`): one viser server, the flight(s) it shows, and their lifecycle.

The app composes the parts of the package and owns what they share: the settings
(:mod:`.settings`), the flying vehicles (:class:`~.track.Track`, one per Simulation), the
scene (:mod:`.scene`), the control panel (:mod:`.panel`), the plots (:mod:`.plots`) and the
loop thread that steps and draws them (:mod:`.loop`). Its public helpers (:meth:`ViewerApp.reset`,
:meth:`ViewerApp.set_speed`, ...) are what the panel's callbacks call: each queues its change
for the loop thread and returns a Future; the change itself (the ``_``-methods here) runs on
that thread, between physics chunks. :func:`serve` runs one app until Ctrl-C.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import math
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import viser

from quad_mj.analysis.figures import CONTROLLER_COLORS, CONTROLLER_LABELS
from quad_mj.config import Config
from quad_mj.errors import ConfigError, QuadMjError
from quad_mj.sim.simulation import Simulation

from .loop import SimLoop
from .panel import Panel
from .plantctl import PlantActions
from .plots import Plots
from .scene import Scene
from .settings import SPEEDS, Settings, check_pair, vehicle_configs
from .track import SAMPLE_DT, Track

__all__ = ["ViewerApp", "serve"]

_TRAIL_FALLBACK = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd")


class ViewerApp(PlantActions):
    """A viser server showing live flight(s) of quad-mj.

    The wind, drag, motor and sensor helpers (:meth:`set_wind`, :meth:`gust_now`, ...) come
    from :class:`~.plantctl.PlantActions`.

    Args:
      cfg: the run configuration (as for ``quad-mj run``).
      host, port: where to listen; ``port=0`` picks a free port (see :attr:`port`).
      fps: scene update rate, Hz of wall time.
      speed: initial speed factor (sim s per wall s; ``math.inf`` = as fast as it goes).
      loop_at_end: reset and fly again when the run reaches ``sim.duration``.
      paused: start paused (the loop then steps nothing until :meth:`resume`).

    Call :meth:`start` to run the sim loop in a background thread, :meth:`stop` to end
    it and the server. Every action helper returns a Future that completes once the
    loop thread has applied it.
    """

    def __init__(self, cfg: Config, host: str = "127.0.0.1", port: int = 0, *, fps: float = 40.0,
                 speed: float = 1.0, loop_at_end: bool = False, paused: bool = False) -> None:
        self.cfg = cfg
        self.host = host
        self.fps = float(fps)
        from quad_mj.serving import quiet_bad_clients

        quiet_bad_clients()  # junk on the websocket: one line per bad client, not a traceback
        self.server = viser.ViserServer(host=host, port=port, label="quad-mj", verbose=False)
        self.port: int = self.server.get_port()
        if port and self.port != int(port):  # the real bind failed (another viewer took the port since
            self.server.stop()  # check_address): viser moved on to the next port; refuse as check_address does
            raise QuadMjError(f"--port {port}: already in use on {host}")
        self.paused = bool(paused)
        self.message = ""
        """The last error or notice shown in the GUI (a bad setting, a divergence)."""
        self.loop_at_end = loop_at_end
        self.sims: list[Simulation] = []
        self.tracks: list[Track] = []
        """The flying vehicles, one per Simulation of :attr:`sims`."""
        self._settings = Settings.of(cfg)
        self._speed = float(speed)
        self._stopped = False
        self.scene = Scene(self.server)
        self.nodes: dict[str, Any] = self.scene.nodes
        """Scene-node handles by scene path (the static ones and the current vehicles/trails)."""
        self.loop = SimLoop(self)
        self.panel = Panel(self)
        self.gui: dict[str, Any] = self.panel.controls
        """GUI handles by label."""
        self.plots = Plots(self.server, self.panel.plot_folder)
        self._rebuild()

    # ---- read-outs ---------------------------------------------------------------------
    @property
    def sim_time(self) -> float:
        """Simulated time of the flight now, s (the furthest of the sims)."""
        sims = self.sims
        return max(s.time for s in sims) if sims else 0.0

    @property
    def speed(self) -> float:
        """Speed factor, sim s per wall s (``math.inf``: max)."""
        return self._speed

    @property
    def settings(self) -> Settings:
        """What the GUI can change, as applied now (read only: change it with the action helpers)."""
        return self._settings

    @property
    def side_by_side(self) -> bool:
        return self._settings.side_by_side

    @property
    def state(self) -> str:
        """"paused", "done" (every vehicle's run ended) or "flying"."""
        return "paused" if self.paused else ("done" if not self.loop.active() else "flying")

    @property
    def rtf(self) -> float:
        """Measured real-time factor (sim s per wall s) over the last ~0.5 s of flight; 0 when idle."""
        return self.loop.rtf

    @property
    def frames_sent(self) -> int:
        """Scene updates pushed so far (one ``server.atomic()`` block each)."""
        return self.scene.frames_sent

    @property
    def follow(self) -> bool:
        return self.scene.follow

    @property
    def show_axes(self) -> bool:
        return self.scene.show_axes

    @property
    def show_thrust(self) -> bool:
        return self.scene.show_thrust

    def node_names(self) -> list[str]:
        """A snapshot of the scene paths in :attr:`nodes` (safe while the loop runs)."""
        with self.scene.lock:
            return list(self.nodes)

    @property
    def running(self) -> bool:
        """The loop thread is alive."""
        return self.loop.running

    # ---- lifecycle ---------------------------------------------------------------------
    def start(self) -> None:
        """Run the sim loop in a background (daemon) thread."""
        self.loop.start()

    def stop(self, timeout: float = 30.0) -> None:
        """Stop the sim loop (after its current chunk) and the server (idempotent)."""
        if self._stopped:
            return
        self._stopped = True
        self.loop.stop(timeout)  # fails whatever is still queued
        # a GUI value set while the server closes is never delivered, which is what stopping means
        warnings.filterwarnings("ignore", message="Queued a GuiUpdate", category=UserWarning)
        self.server.stop()

    # ---- actions (any thread) ----------------------------------------------------------
    def enqueue(self, action: Callable[[], Any]) -> concurrent.futures.Future:
        """Run ``action()`` on the loop thread between physics chunks; a Future of its result."""
        fut: concurrent.futures.Future = concurrent.futures.Future()
        if self._stopped:
            fut.cancel()
        else:
            self.loop.enqueue(action, fut)
        return fut

    def reset(self) -> concurrent.futures.Future:
        """Back to t = 0 with the current settings (trails and plots cleared)."""
        return self.enqueue(self.reset_now)

    def pause(self) -> concurrent.futures.Future:
        return self.enqueue(lambda: self._set_paused(True))

    def resume(self) -> concurrent.futures.Future:
        return self.enqueue(lambda: self._set_paused(False))

    def toggle_pause(self) -> concurrent.futures.Future:
        """Pause if flying, resume if paused (decided on the loop thread)."""
        return self.enqueue(lambda: self._set_paused(not self.paused))

    def drop_mass_now(self) -> concurrent.futures.Future:
        """Remove the configured fraction (``events.mass_drop.fraction``) of every vehicle's mass now."""
        return self.enqueue(self._do_drop)

    def update_settings(self, **changes: Any) -> concurrent.futures.Future:
        """Change any fields of :class:`~.settings.Settings` at once; rebuilds and resets if the flight changes."""
        return self.enqueue(lambda: self._change(**changes))

    def set_controller(self, name: str) -> concurrent.futures.Future:
        """Fly controller ``name`` (single-vehicle mode); rebuilds and resets."""
        return self.update_settings(controller=name)

    def set_trajectory(self, kind: str) -> concurrent.futures.Future:
        """Fly reference ``kind`` (one of REFERENCE_KINDS, parameters from the config); rebuilds and resets."""
        return self.update_settings(trajectory=kind)

    def set_disturbance(self, enabled: bool, scale: float | None = None) -> concurrent.futures.Future:
        """Switch the paper's disturbances d1..d6 and their scale; rebuilds and resets."""
        kw: dict[str, Any] = {"disturbance": bool(enabled)}
        if scale is not None:
            kw["disturbance_scale"] = float(scale)
        return self.update_settings(**kw)

    def set_mass_drop(self, enabled: bool, time_s: float | None = None,
                      fraction: float | None = None) -> concurrent.futures.Future:
        """The mass drop: the scheduled one on/off, its time (s) and the fraction removed (also
        by "Drop mass now"); rebuilds and resets."""
        kw: dict[str, Any] = {"drop_enabled": bool(enabled)}
        if time_s is not None:
            kw["drop_time"] = float(time_s)
        if fraction is not None:
            kw["drop_fraction"] = float(fraction)
        return self.update_settings(**kw)

    def set_side_by_side(self, on: bool, pair: Sequence[str] | None = None) -> concurrent.futures.Future:
        """Fly two controllers at once from the same start (``pair``: two different registered
        names, default the last pair, first GFTSM-RBF and GFTSM); rebuilds and resets when on."""
        kw: dict[str, Any] = {"side_by_side": bool(on)}
        if pair is not None:
            kw["pair"] = tuple(pair)
        return self.update_settings(**kw)

    def set_side(self, i: int, name: str) -> concurrent.futures.Future:
        """Controller ``name`` as side ``i`` (0: A, 1: B) of the side-by-side pair."""
        return self.enqueue(lambda: self._set_side(i, name))

    def set_speed(self, x: float | str) -> concurrent.futures.Future:
        """Speed factor: a number in [0.1, 10] or ``"max"``/``math.inf`` (takes effect without a reset)."""
        v = SPEEDS[x] if isinstance(x, str) else float(x)
        return self.enqueue(lambda: self._set_speed(v))

    def set_loop_at_end(self, on: bool) -> concurrent.futures.Future:
        """Reset and fly again when the run reaches ``sim.duration`` (or stop there)."""
        return self.enqueue(lambda: setattr(self, "loop_at_end", bool(on)))

    def set_view(self, *, follow: bool | None = None, axes: bool | None = None,
                 thrust: bool | None = None) -> concurrent.futures.Future:
        """Camera follow, body axes and thrust arrows on/off."""
        return self.enqueue(lambda: self._set_view(follow, axes, thrust))

    # ---- action bodies (loop thread) ---------------------------------------------------
    def reset_now(self) -> None:
        """Back to t = 0 now (loop thread only: from elsewhere call :meth:`reset`)."""
        for tr in self.tracks:
            tr.sim.reset()
        self.message = ""
        self._after_reset()

    def _set_paused(self, paused: bool) -> None:
        self.paused = paused
        self.panel.sync(self)

    def _set_speed(self, v: float) -> None:
        if not (v == math.inf or 0.01 <= v <= 1000.0):
            raise ValueError(f"speed must be in [0.01, 1000] or max, got {v}")
        self._speed = v
        self.panel.sync(self)

    def _set_view(self, follow: bool | None, axes: bool | None, thrust: bool | None) -> None:
        sc = self.scene
        if follow is not None:
            sc.follow = bool(follow)
        if axes is not None:
            sc.set_axes(self.tracks, bool(axes))
        if thrust is not None:
            sc.set_thrust(self.tracks, bool(thrust))
        self.panel.show_view(self)
        sc.dirty = True

    def _do_drop(self) -> None:
        for tr in self.tracks:
            if tr.sim.status == "running":
                tr.sim.drop_mass()
        self.scene.dirty = True

    def _change(self, **kw: Any) -> None:
        new, notice = self.air_needs_drag(self._settings, dataclasses.replace(self._settings, **kw))
        if new == self._settings:
            return
        if new.pair != self._settings.pair:
            try:
                check_pair(new.pair)
            except ConfigError as e:
                self.message = str(e)
                self.panel.sync(self)
                raise
        old = self._settings
        self._settings = new
        if not new.side_by_side and not old.side_by_side and dataclasses.replace(old, pair=new.pair) == new:
            self.panel.sync(self)  # only the (unused) pair changed: nothing to rebuild
            return
        try:
            self._rebuild()
        except (QuadMjError, ValueError) as e:
            self._settings = old
            self.message = str(e).removeprefix("--set: ")  # the viewer's own overrides: the key says enough
            self.panel.sync(self)
            if isinstance(e, ConfigError):
                raise ConfigError(self.message) from None
            raise
        self.message = notice

    def _set_side(self, i: int, name: str) -> None:
        pair = list(self._settings.pair)
        pair[i] = name
        self._change(pair=(pair[0], pair[1]))

    # ---- building ----------------------------------------------------------------------
    def _rebuild(self) -> None:
        """New Simulation(s) for the current settings; new vehicle nodes, reference, plots."""
        sims = [(Simulation(c), n) for c, n in vehicle_configs(self.cfg, self._settings)]  # raises first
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
        self.panel.sync(self)
        self._after_reset()

    def _after_reset(self) -> None:
        """Clear trails and plot buffers after the sims went back to t = 0."""
        sc = self.tracks[0].sim.cfg.sim
        row_dt = sc.substeps * sc.log_every / sc.physics_hz  # s of sim time per log row
        self.loop.restart(max(1, int(round(SAMPLE_DT / row_dt))))
        self.plots.clear()
        with self.scene.lock:
            for tr in self.tracks:
                self.scene.clear_trail(tr)
            self.scene.reset_marker(self.tracks[0].sim)
        self.scene.dirty = True


def serve(cfg: Config, host: str = "127.0.0.1", port: int = 8080, *, checked: bool = False) -> None:
    """Serve the viewer of ``cfg`` at http://host:port until Ctrl-C (prints the URL).

    Unless ``checked`` (the CLI did it), the address, the config and the model are checked
    first (:func:`quad_mj.serving.check_address`), so a bad one is a one-line
    QuadMjError before any server starts.
    """
    if not checked:
        from quad_mj.serving import check_address, exposure_warning

        loopback = check_address(host, port)
        Simulation(cfg)
        if not loopback:
            print(exposure_warning(host, port), file=sys.stderr, flush=True)
    app = ViewerApp(cfg, host=host, port=port)
    app.start()
    print(f"quad-mj viewer: http://{host}:{app.port}", flush=True)
    if host in ("0.0.0.0", "::"):
        print(f"  (listening on all interfaces: open http://<this-host>:{app.port})", flush=True)
    try:  # Ctrl-C and SIGTERM go on to the caller (the CLI exits 130 / 143, as run does)
        while app.running:
            time.sleep(0.2)
    finally:
        app.stop()
