"""Live browser viewer of a quad-mj flight (``quad-mj view``), built on viser.

One :class:`ViewerApp` owns a viser server and the :class:`~quad_mj.simulation.Simulation`
(s) it flies. The design follows mjlab's viewer:

* **One thread touches MuJoCo.** GUI callbacks (viser's thread pool) and the public
  helpers (:meth:`ViewerApp.reset`, ...) only put an action on a thread-safe queue. The
  sim-loop thread drains the queue between physics chunks, so MjData and MuJoCo's
  process-global control callback are only ever used from that thread.
* **Physics decoupled from rendering.** Each frame (``fps``, default 40 Hz) the loop
  steps as many physics steps as the wall clock owes at the chosen speed (0.1x .. 10x),
  or at ``max`` as many as fit the frame minus the measured cost of a push, in a few
  large ``step(n)`` calls; then it takes trail and plot samples from the new log rows
  (one every ``SAMPLE_DT`` of sim time, so the pictures do not depend on the speed)
  and pushes poses, trails and arrows in one ``server.atomic()`` block. The plots and
  the read-outs refresh at lower rates.
* **Same flight as ``quad-mj run``.** The viewer builds the Simulation from the same
  config and only chooses how many steps each ``step(n)`` call takes; the flight does
  not depend on the chunking (``tests/test_viewer.py`` checks it bit for bit).

Scene (viser world frame = MuJoCo world frame, z up, metres)::

    /grid                 floor grid
    /reference/path       the whole reference trajectory (sent once per reset)
    /reference/point      the reference position now
    /vehicles/<i>         frame node at the vehicle body pose, body axes toggled
    /vehicles/<i>/mesh<k> the airframe's own MJCF geoms, one mesh per colour, body frame
    /vehicles/<i>/thrust  one arrow per rotor along its axis, length ~ thrust
    /trails/<i>/c<n>      committed trail chunks (oldest removed beyond TRAIL_POINTS)
    /trails/<i>/head      the trail from the last chunk to the vehicle, updated each frame

A browser that connects later receives the whole current scene from viser; clients
closing change nothing (the loop never waits for a client).
"""

from __future__ import annotations

import collections
import concurrent.futures
import dataclasses
import math
import queue
import threading
import time
import traceback
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import trimesh
import viser
from viser import uplot

from quad_mj import controllers
from quad_mj.config import Config, load_config
from quad_mj.errors import ConfigError, DivergenceError, QuadMjError
from quad_mj.figures import CONTROLLER_COLORS, CONTROLLER_LABELS
from quad_mj.metrics import compute_metrics
from quad_mj.references import REFERENCE_KINDS
from quad_mj.scene_mesh import vehicle_meshes
from quad_mj.simulation import Simulation

__all__ = ["ViewerApp", "serve", "vehicle_meshes", "SPEEDS", "SIDE_BY_SIDE"]

#: Speed choices of the GUI: label -> sim seconds per wall second (inf: as fast as it goes).
SPEEDS: dict[str, float] = {
    "0.1x": 0.1, "0.25x": 0.25, "0.5x": 0.5, "1x": 1.0, "2x": 2.0, "5x": 5.0, "10x": 10.0, "max": math.inf,
}
#: The two controllers flown at once in side-by-side mode by default (any two registered ones can be chosen).
SIDE_BY_SIDE: tuple[str, str] = ("gftsm_rbf", "gftsm")

SAMPLE_DT = 0.02
"""Sim time between trail and plot samples, s (50 Hz of sim time at any speed)."""
TRAIL_POINTS = 4000
"""Most trail points kept per vehicle (older chunks are removed)."""
TRAIL_CHUNK = 25
"""Trail points per committed chunk node (a multiple of it when a frame brings more)."""
PLOT_WINDOW = 10.0
"""Sliding window of the live plots, s of sim time."""
PLOT_HZ = 8.0
"""Plot refresh rate, Hz of wall time."""
READOUT_HZ = 4.0
"""Read-out refresh rate, Hz of wall time (the metrics: at most once a second, rarer for long logs)."""

_AXIS_COLORS = ("#d62728", "#2ca02c", "#1f77b4")  # x, y, z (single-vehicle plots)
_DASHES: tuple[tuple[float, ...], ...] = ((), (6.0, 3.0), (2.0, 2.0), (8.0, 2.0, 2.0, 2.0))
_ROTOR_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f")
_TRAIL_FALLBACK = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd")
_ARROW_RGB = (255, 150, 20)


# --------------------------------------------------------------------------- airframe meshes


def _rgb(color: str) -> tuple[int, int, int]:
    """'#rrggbb' -> (r, g, b) 0..255."""
    c = color.lstrip("#")
    return int(c[0:2], 16), int(c[2:4], 16), int(c[4:6], 16)


# --------------------------------------------------------------------------- settings and per-vehicle state


@dataclasses.dataclass
class _Settings:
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

    @classmethod
    def of(cls, cfg: Config) -> _Settings:
        md = cfg.events.mass_drop
        return cls(cfg.controller.name, cfg.trajectory.kind, bool(cfg.disturbance.enabled),
                   float(cfg.disturbance.scale), bool(md.enabled), float(md.time), float(md.fraction), False)


class _Track:
    """Scene handles and sample buffers of one flying vehicle."""

    def __init__(self, index: int, sim: Simulation, color: str, label: str) -> None:
        self.index = index
        self.sim = sim
        self.color = color
        self.label = label
        self.rgb = _rgb(color)
        self.frame: Any = None
        self.arrows: Any = None
        self.head: Any = None
        self.chunks: collections.deque[tuple[Any, int]] = collections.deque()  # (handle, n points)
        self.n_trail = 0
        self.pending: list[np.ndarray] = []
        self.metrics: dict[str, Any] = {}
        self.last: np.ndarray | None = None  # last committed trail point
        self.tip: np.ndarray | None = None  # newest logged position, m
        self.ref: np.ndarray | None = None  # newest logged reference position, m
        self.col0 = 0  # first plot-buffer column of this vehicle
        self.thrust_ids: list[int] = []  # actuators with a thrust axis (arrows)
        self.arrow_scale = 0.0  # m of arrow per unit command


def _segments(points: np.ndarray) -> np.ndarray:
    """(N, 3) polyline -> (N-1, 2, 3) line segments."""
    return np.stack([points[:-1], points[1:]], axis=1)


def _wrap_array(a: np.ndarray) -> np.ndarray:
    """Angles, rad, wrapped to [-pi, pi)."""
    return (a + np.pi) % (2.0 * np.pi) - np.pi


_LOG_KEYS = ("t", "pos", "pos_ref", "att", "att_ref", "thrust")


def _log_rows(sim: Simulation, idx: np.ndarray | slice) -> dict[str, np.ndarray]:
    """Rows ``idx`` (below ``sim.n_logged``) of the log's t, pos, pos_ref, att, att_ref, thrust
    (views for a slice; ``Simulation.log()`` copies the whole log, too slow 40 times a second)."""
    return sim.log_rows(idx, _LOG_KEYS)


# --------------------------------------------------------------------------- the app


class ViewerApp:
    """A viser server showing live flight(s) of quad-mj.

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
        self.server = viser.ViserServer(host=host, port=port, label="quad-mj", verbose=False)
        self.port: int = self.server.get_port()
        self.nodes: dict[str, Any] = {}
        """Scene-node handles by scene path (the static ones and the current vehicles/trails)."""
        self.gui: dict[str, Any] = {}
        """GUI handles by label."""
        self.paused = bool(paused)
        self.frames_sent = 0
        """Scene updates pushed so far (one ``server.atomic()`` block each)."""
        self.rtf = 0.0
        """Measured real-time factor (sim s per wall s) over the last ~0.5 s of flight; 0 when idle."""
        self.message = ""
        """The last error or notice shown in the GUI (a bad setting, a divergence)."""
        self.loop_at_end = loop_at_end
        self.follow = False
        self.show_axes = False
        self.show_thrust = True
        self.sims: list[Simulation] = []
        self._settings = _Settings.of(cfg)
        self._speed = float(speed)
        self._actions: queue.SimpleQueue[tuple[Callable[[], Any], concurrent.futures.Future]] = queue.SimpleQueue()
        self._stop = threading.Event()
        self._stopped = False
        self._thread: threading.Thread | None = None
        self._tracks: list[_Track] = []
        self._mesh_cache: dict[str, list[trimesh.Trimesh]] = {}
        self._clock = 0  # physics steps since the last reset (max over the sims)
        self._row_stride = 1  # log rows per trail/plot sample
        self._next_row = 0  # log row of the next trail/plot sample
        self._step_cost = 2e-5  # wall s per physics step (all sims), measured
        self._push_cost = 2e-3  # wall s of one scene push + GUI refresh, measured
        self._metrics_every = 1.0  # wall s between metric updates (grows with their cost)
        self._plots: list[tuple[Any, list[int]]] = []  # (uplot handle, buffer columns after t)
        self._pbuf = np.zeros((1, 1))
        self._pn = 0
        self._trail_seq = 0
        self._dirty = True
        self._t_plot = self._t_readout = self._t_metrics = 0.0
        self._rtf_mark: tuple[float, float] | None = None
        self._anchor: tuple[float, int] | None = None
        self._pn_sent = -1
        self._readout_sent = ""
        self._lock = threading.Lock()  # guards handle creation/removal vs. the scene push
        self._connected_at: dict[int, float] = {}
        self._initial_view: tuple[tuple[float, ...], tuple[float, ...]] | None = None
        self.server.on_client_connect(lambda c: self._connected_at.__setitem__(c.client_id, time.perf_counter()))
        self.server.on_client_disconnect(lambda c: self._connected_at.pop(c.client_id, None))
        self._build_static_scene()
        self._build_gui()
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
    def side_by_side(self) -> bool:
        return self._settings.side_by_side

    def node_names(self) -> list[str]:
        """A snapshot of the scene paths in :attr:`nodes` (safe while the loop runs)."""
        with self._lock:
            return list(self.nodes)

    @property
    def running(self) -> bool:
        """The loop thread is alive."""
        return self._thread is not None and self._thread.is_alive()

    # ---- lifecycle ---------------------------------------------------------------------
    def start(self) -> None:
        """Run the sim loop in a background (daemon) thread."""
        if self.running:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._loop, name="quad-mj-viewer", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 30.0) -> None:
        """Stop the sim loop (after its current chunk) and the server (idempotent)."""
        if self._stopped:
            return
        self._stopped = True
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
        self._thread = None
        while True:  # fail whatever is still queued
            try:
                _, fut = self._actions.get_nowait()
            except queue.Empty:
                break
            fut.cancel()
        self.server.stop()

    # ---- actions (any thread) ----------------------------------------------------------
    def enqueue(self, action: Callable[[], Any]) -> concurrent.futures.Future:
        """Run ``action()`` on the loop thread between physics chunks; a Future of its result."""
        fut: concurrent.futures.Future = concurrent.futures.Future()
        if self._stopped:
            fut.cancel()
        else:
            self._actions.put((action, fut))
        return fut

    def reset(self) -> concurrent.futures.Future:
        """Back to t = 0 with the current settings (trails and plots cleared)."""
        return self.enqueue(self._do_reset)

    def pause(self) -> concurrent.futures.Future:
        return self.enqueue(lambda: self._set_paused(True))

    def resume(self) -> concurrent.futures.Future:
        return self.enqueue(lambda: self._set_paused(False))

    def drop_mass_now(self) -> concurrent.futures.Future:
        """Remove the configured fraction (``events.mass_drop.fraction``) of every vehicle's mass now."""
        return self.enqueue(self._do_drop)

    def set_controller(self, name: str) -> concurrent.futures.Future:
        """Fly controller ``name`` (single-vehicle mode); rebuilds and resets."""
        return self.enqueue(lambda: self._change(controller=name))

    def set_trajectory(self, kind: str) -> concurrent.futures.Future:
        """Fly reference ``kind`` (one of REFERENCE_KINDS, parameters from the config); rebuilds and resets."""
        return self.enqueue(lambda: self._change(trajectory=kind))

    def set_disturbance(self, enabled: bool, scale: float | None = None) -> concurrent.futures.Future:
        """Switch the paper's disturbances d1..d6 and their scale; rebuilds and resets."""
        kw: dict[str, Any] = {"disturbance": bool(enabled)}
        if scale is not None:
            kw["disturbance_scale"] = float(scale)
        return self.enqueue(lambda: self._change(**kw))

    def set_mass_drop(self, enabled: bool, time_s: float | None = None,
                      fraction: float | None = None) -> concurrent.futures.Future:
        """The mass drop: the scheduled one on/off, its time (s) and the fraction removed (also
        by "Drop mass now"); rebuilds and resets."""
        kw: dict[str, Any] = {"drop_enabled": bool(enabled)}
        if time_s is not None:
            kw["drop_time"] = float(time_s)
        if fraction is not None:
            kw["drop_fraction"] = float(fraction)
        return self.enqueue(lambda: self._change(**kw))

    def set_side_by_side(self, on: bool, pair: Sequence[str] | None = None) -> concurrent.futures.Future:
        """Fly two controllers at once from the same start (``pair``: two different registered
        names, default the last pair, first GFTSM-RBF and GFTSM); rebuilds and resets when on."""
        kw: dict[str, Any] = {"side_by_side": bool(on)}
        if pair is not None:
            kw["pair"] = tuple(pair)
        return self.enqueue(lambda: self._change(**kw))

    def set_speed(self, x: float | str) -> concurrent.futures.Future:
        """Speed factor: a number in [0.1, 10] or ``"max"``/``math.inf`` (takes effect without a reset)."""
        v = SPEEDS[x] if isinstance(x, str) else float(x)
        return self.enqueue(lambda: self._set_speed(v))

    def set_view(self, *, follow: bool | None = None, axes: bool | None = None,
                 thrust: bool | None = None) -> concurrent.futures.Future:
        """Camera follow, body axes and thrust arrows on/off."""
        return self.enqueue(lambda: self._set_view(follow, axes, thrust))

    # ---- GUI ---------------------------------------------------------------------------
    def _build_gui(self) -> None:
        gui = self.server.gui
        g = self.gui
        with gui.add_folder("Simulation"):
            g["Pause"] = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE, hint="Pause / resume the flight")
            g["Reset"] = gui.add_button("Reset", icon=viser.Icon.REFRESH, hint="Back to t = 0")
            g["Drop mass now"] = gui.add_button(
                "Drop mass now", color="red", hint="Remove events.mass_drop.fraction of the mass now")
            label = next((k for k, v in SPEEDS.items() if v == self._speed), "1x")
            g["Speed"] = gui.add_dropdown("Speed", tuple(SPEEDS), initial_value=label,
                                          hint="Sim seconds per wall second; max: as fast as it goes")
            g["Loop at end"] = gui.add_checkbox("Loop at end", self.loop_at_end,
                                                hint="Reset and fly again at sim.duration")
        s = self._settings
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
        with gui.add_folder("View"):
            g["Follow camera"] = gui.add_checkbox("Follow camera", self.follow)
            g["Body axes"] = gui.add_checkbox("Body axes", self.show_axes)
            g["Thrust arrows"] = gui.add_checkbox("Thrust arrows", self.show_thrust)
        g["readout"] = gui.add_markdown("")
        self._plot_folder = gui.add_folder("Plots")

        g["Pause"].on_click(lambda _: self.enqueue(lambda: self._set_paused(not self.paused)))
        g["Reset"].on_click(lambda _: self.reset())
        g["Drop mass now"].on_click(lambda _: self.drop_mass_now())
        g["Speed"].on_update(lambda e: self.set_speed(e.target.value))
        g["Loop at end"].on_update(lambda e: self.enqueue(lambda: setattr(self, "loop_at_end", bool(e.target.value))))
        g["Controller"].on_update(lambda e: self.set_controller(e.target.value))
        g["Trajectory"].on_update(lambda e: self.set_trajectory(e.target.value))
        g["Side by side"].on_update(lambda e: self.set_side_by_side(e.target.value))
        g["Side A"].on_update(lambda e: self.enqueue(lambda: self._set_side(0, e.target.value)))
        g["Side B"].on_update(lambda e: self.enqueue(lambda: self._set_side(1, e.target.value)))
        g["Disturbances"].on_update(lambda e: self.set_disturbance(e.target.value))
        g["Disturbance scale"].on_update(lambda e: self.enqueue(
            lambda: self._change(disturbance_scale=float(e.target.value))))
        g["Scheduled drop"].on_update(lambda e: self.set_mass_drop(e.target.value))
        g["Drop time (s)"].on_update(lambda e: self.enqueue(lambda: self._change(drop_time=float(e.target.value))))
        g["Drop fraction"].on_update(lambda e: self.enqueue(
            lambda: self._change(drop_fraction=float(e.target.value))))
        g["Follow camera"].on_update(lambda e: self.set_view(follow=e.target.value))
        g["Body axes"].on_update(lambda e: self.set_view(axes=e.target.value))
        g["Thrust arrows"].on_update(lambda e: self.set_view(thrust=e.target.value))

    def _sync_gui(self) -> None:
        """Show the current settings (after an API call); unchanged values send nothing."""
        s, g = self._settings, self.gui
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
        g["Pause"].label = "Resume" if self.paused else "Pause"
        g["Pause"].icon = viser.Icon.PLAYER_PLAY if self.paused else viser.Icon.PLAYER_PAUSE
        label = next((k for k, v in SPEEDS.items() if v == self._speed), None)
        if label is not None:
            g["Speed"].value = label

    # ---- action bodies (loop thread) ---------------------------------------------------
    def _set_paused(self, paused: bool) -> None:
        self.paused = paused
        self._sync_gui()

    def _set_speed(self, v: float) -> None:
        if not (v == math.inf or 0.01 <= v <= 1000.0):
            raise ValueError(f"speed must be in [0.01, 1000] or max, got {v}")
        self._speed = v
        self._sync_gui()

    def _set_view(self, follow: bool | None, axes: bool | None, thrust: bool | None) -> None:
        if follow is not None:
            self.follow = bool(follow)
            self.gui["Follow camera"].value = self.follow
        if axes is not None:
            self.show_axes = bool(axes)
            self.gui["Body axes"].value = self.show_axes
            for tr in self._tracks:
                tr.frame.show_axes = self.show_axes
        if thrust is not None:
            self.show_thrust = bool(thrust)
            self.gui["Thrust arrows"].value = self.show_thrust
            for tr in self._tracks:
                if tr.arrows is not None:
                    tr.arrows.visible = self.show_thrust
        self._dirty = True

    def _do_drop(self) -> None:
        for tr in self._tracks:
            if tr.sim.status == "running":
                tr.sim.drop_mass()
        self._dirty = True

    def _change(self, **kw: Any) -> None:
        new = dataclasses.replace(self._settings, **kw)
        if new == self._settings:
            return
        if new.pair != self._settings.pair:
            try:
                if len(new.pair) != 2 or new.pair[0] == new.pair[1]:
                    raise ConfigError(f"side by side: pick two different controllers, got {list(new.pair)}")
                for n in new.pair:
                    controllers.get_controller(n, "side by side")
            except ConfigError as e:
                self.message = str(e)
                self._sync_gui()
                raise
        old = self._settings
        self._settings = new
        if not new.side_by_side and not old.side_by_side and dataclasses.replace(old, pair=new.pair) == new:
            self._sync_gui()  # only the (unused) pair changed: nothing to rebuild
            return
        try:
            self._rebuild()
        except (QuadMjError, ValueError) as e:
            self._settings = old
            self.message = str(e)
            self._sync_gui()
            raise
        self.message = ""

    def _set_side(self, i: int, name: str) -> None:
        pair = list(self._settings.pair)
        pair[i] = name
        self._change(pair=(pair[0], pair[1]))

    def _do_reset(self) -> None:
        for tr in self._tracks:
            tr.sim.reset()
        self.message = ""
        self._after_reset()

    # ---- building ----------------------------------------------------------------------
    def _configs(self) -> list[tuple[Config, str]]:
        """(config, controller name) of each vehicle for the current settings."""
        s, base = self._settings, self.cfg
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
        if s.side_by_side:
            names = list(s.pair)
        else:
            names = [s.controller]
        out = []
        for n in names:
            o = over + ([("controller.name", n)] if n != base.controller.name else [])
            out.append((load_config(data=base.to_dict(), overrides=o) if o else base, n))
        return out

    def _rebuild(self) -> None:
        """New Simulation(s) for the current settings; new vehicle nodes, reference, plots."""
        sims = [(Simulation(c), n) for c, n in self._configs()]  # raises before anything changes
        with self._lock:
            for tr in self._tracks:
                self._remove_track_nodes(tr)
            self._tracks = []
            for i, (sim, name) in enumerate(sims):
                color = CONTROLLER_COLORS.get(name, _TRAIL_FALLBACK[i % len(_TRAIL_FALLBACK)])
                tr = _Track(i, sim, color, CONTROLLER_LABELS.get(name, name))
                self._add_track_nodes(tr)
                self._tracks.append(tr)
            self.sims = [tr.sim for tr in self._tracks]
            self._send_reference()
            self._build_plots()
        self._sync_gui()
        self._after_reset()

    def _after_reset(self) -> None:
        """Clear trails and plot buffers after the sims went back to t = 0."""
        sc = self._tracks[0].sim.cfg.sim
        row_dt = sc.substeps * sc.log_every / sc.physics_hz  # s of sim time per log row
        self._row_stride = max(1, int(round(SAMPLE_DT / row_dt)))
        self._next_row = 0
        self._clock = 0
        self._pn = 0
        with self._lock:
            for tr in self._tracks:
                while tr.chunks:
                    h, _ = tr.chunks.popleft()
                    self.nodes.pop(h.name, None)
                    h.remove()
                tr.n_trail = 0
                tr.pending = []
                tr.last = None
                tr.tip = None
                tr.metrics = {}
                tr.ref = None
            if "/reference/point" in self.nodes:
                t0 = self._tracks[0].sim.reference.sample_array(np.zeros(1))[0, :3]
                self.nodes["/reference/point"].position = t0
        self._rtf_mark = None
        self._t_metrics = 0.0
        self._dirty = True

    def _build_static_scene(self) -> None:
        sc = self.server.scene
        sc.set_up_direction("+z")
        sc.configure_default_lights(enabled=True, cast_shadow=False)

    def _add_node(self, name: str, handle: Any) -> Any:
        self.nodes[name] = handle
        return handle

    def _meshes(self, sim: Simulation) -> list[trimesh.Trimesh]:
        key = str(sim.model_path)
        if key not in self._mesh_cache:
            self._mesh_cache[key] = vehicle_meshes(sim.model, sim.airframe.body_id)
        return self._mesh_cache[key]

    def _span(self, sim: Simulation) -> float:
        """Vehicle size, m: the farthest rotor (or mesh vertex) from the body origin."""
        r = max((float(np.linalg.norm(ro.position)) for ro in sim.airframe.rotors), default=0.0)
        for m in self._meshes(sim):
            r = max(r, float(np.linalg.norm(m.vertices, axis=1).max()))
        return r if r > 0 else 0.2

    def _add_track_nodes(self, tr: _Track) -> None:
        sc = self.server.scene
        sim = tr.sim
        span = self._span(sim)
        pos, quat = sim.vehicle_pose()
        base = f"/vehicles/{tr.index}"
        tr.frame = self._add_node(base, sc.add_frame(
            base, show_axes=self.show_axes, axes_length=1.2 * span, axes_radius=0.02 * span,
            position=pos, wxyz=quat))
        for k, m in enumerate(self._meshes(sim)):
            self._add_node(f"{base}/mesh{k}", sc.add_mesh_trimesh(f"{base}/mesh{k}", m, cast_shadow=False))
        af = sim.airframe
        tr.thrust_ids = [i for i, ro in enumerate(af.rotors) if np.linalg.norm(ro.axis) > 0]
        if tr.thrust_ids:
            hi = max(float(af.rotors[i].hi) for i in tr.thrust_ids) or 1.0
            tr.arrow_scale = span / hi  # m per N: full thrust = one arm length
            pts = self._arrow_points(tr)
            tr.arrows = self._add_node(f"{base}/thrust", sc.add_arrows(
                f"{base}/thrust", pts, colors=_ARROW_RGB, shaft_radius=0.012 * span, head_radius=0.03 * span,
                head_length=0.08 * span, visible=self.show_thrust))
        tr.head = self._add_node(f"/trails/{tr.index}/head", sc.add_line_segments(
            f"/trails/{tr.index}/head", np.zeros((1, 2, 3)), colors=tr.rgb, thickness=3.0,
            thickness_units="screen"))

    def _remove_track_nodes(self, tr: _Track) -> None:
        for prefix in (f"/vehicles/{tr.index}", f"/trails/{tr.index}"):
            for name in [n for n in self.nodes if n == prefix or n.startswith(prefix + "/")]:
                del self.nodes[name]
        tr.frame.remove()  # children go with it
        tr.head.remove()
        while tr.chunks:
            tr.chunks.popleft()[0].remove()

    def _arrow_points(self, tr: _Track) -> np.ndarray:
        """(n, 2, 3) thrust arrows in the body frame: rotor position -> + axis * thrust * scale."""
        af = tr.sim.airframe
        ctrl = tr.sim.data.ctrl
        out = np.empty((len(tr.thrust_ids), 2, 3))
        for j, i in enumerate(tr.thrust_ids):
            ro = af.rotors[i]
            p = ro.position + af.com_offset
            out[j, 0] = p
            out[j, 1] = p + ro.axis * max(float(ctrl[i]) * tr.arrow_scale, 1e-4)
        return out

    def _send_reference(self) -> None:
        """The whole reference path, the current-reference marker, the floor grid and the initial camera."""
        sc = self.server.scene
        sim = self._tracks[0].sim
        dur = sim.cfg.sim.duration
        n = int(min(4000, max(200, dur / SAMPLE_DT))) + 1
        pts = sim.reference.sample_array(np.linspace(0.0, dur, n))[:, :3]
        path = _segments(pts)
        self._add_node("/reference/path", sc.add_line_segments(
            "/reference/path", path, colors=_rgb(CONTROLLER_COLORS["reference"]), thickness=2.0,
            thickness_units="screen"))
        self._add_node("/reference/point", sc.add_icosphere(
            "/reference/point", radius=0.03, color=(40, 40, 40), position=pts[0], cast_shadow=False))
        p0 = np.array(sim.cfg.sim.initial_position, dtype=float)
        lo = np.minimum(pts.min(axis=0), p0)
        hi = np.maximum(pts.max(axis=0), p0)
        center = 0.5 * (lo + hi)
        size = float(max(4.0, 2.0 * math.ceil(float(np.max(hi[:2] - lo[:2])) / 2.0 + 1.0)))
        self._add_node("/grid", sc.add_grid(
            "/grid", width=size, height=size, cell_size=0.5, section_size=1.0,
            position=(round(center[0]), round(center[1]), min(0.0, float(lo[2]))), shadow_opacity=0.0))
        extent = float(max(1.0, np.max(hi - lo)))
        view = (tuple(center), tuple(center + extent * np.array([0.9, -1.2, 0.7])))
        if view != self._initial_view:  # only a new trajectory re-frames the browsers' cameras
            self._initial_view = view
            cam = self.server.initial_camera
            cam.look_at, cam.position = view

    def _build_plots(self) -> None:
        """The three uPlot charts for the current vehicles; buffer layout per vehicle:
        e_x, e_y, e_z (m); roll, pitch, yaw, roll_d, pitch_d, yaw_d (deg); thrusts (actuator units)."""
        for h, _ in self._plots:
            h.remove()
        self._plots = []
        multi = len(self._tracks) > 1
        col = 1
        err: list[tuple[int, uplot.Series]] = []
        att: list[tuple[int, uplot.Series]] = []
        thr: list[tuple[int, uplot.Series]] = []
        for tr in self._tracks:
            tr.col0 = col
            pre = f"{tr.label} " if multi else ""
            for j, a in enumerate("xyz"):
                stroke, dash = (tr.color, _DASHES[j]) if multi else (_AXIS_COLORS[j], ())
                err.append((col + j, uplot.Series(label=f"{pre}e_{a}", stroke=stroke, dash=dash, width=1.5)))
            for j, a in enumerate(("roll", "pitch", "yaw")):
                stroke, dash = (tr.color, _DASHES[j]) if multi else (_AXIS_COLORS[j], ())
                att.append((col + 3 + j, uplot.Series(label=f"{pre}{a}", stroke=stroke, dash=dash, width=1.5)))
                if not multi or tr.index == 0:
                    ref_stroke = CONTROLLER_COLORS["reference"] if multi else _AXIS_COLORS[j]
                    att.append((col + 6 + j, uplot.Series(label=f"{a}_d", stroke=ref_stroke,
                                                          dash=(5.0, 3.0) if not multi else _DASHES[j], width=1.0)))
            nu = tr.sim.airframe.nu
            for k, ro in enumerate(tr.sim.airframe.rotors):
                stroke, dash = (tr.color, _DASHES[k % 4]) if multi else (_ROTOR_COLORS[k % 8], ())
                thr.append((col + 9 + k, uplot.Series(label=f"{pre}{ro.name}", stroke=stroke, dash=dash, width=1.5)))
            col += 9 + nu
        w = max(1, int(round(PLOT_WINDOW / SAMPLE_DT)))
        self._pbuf = np.zeros((w, col))
        self._pn = 0
        with self._plot_folder:
            wrench = any(t.sim.airframe.style == "wrench" for t in self._tracks)
            thrust_title = "Actuator commands (N; moments N m)" if wrench else "Actuator commands (N)"
            for title, items in (("Position error (m)", err), ("Attitude vs reference (deg)", att),
                                 (thrust_title, thr)):
                cols = [c for c, _ in items]
                series = (uplot.Series(label="t (s)"), *(s for _, s in items))
                h = self.server.gui.add_uplot(
                    data=tuple(np.zeros(1) for _ in range(len(cols) + 1)), series=series, title=title,
                    scales={"x": uplot.Scale(time=False, auto=True), "y": uplot.Scale(auto=True)},
                    legend=uplot.Legend(show=True, live=False), aspect=1.6)
                self._plots.append((h, cols))

    # ---- the sim loop (its own thread) -------------------------------------------------
    def _drain(self) -> bool:
        """Apply every queued action; True if any ran."""
        ran = False
        while True:
            try:
                action, fut = self._actions.get_nowait()
            except queue.Empty:
                return ran
            ran = True
            if not fut.set_running_or_notify_cancel():
                continue
            try:
                fut.set_result(action())
            except Exception as e:  # a bad setting must not kill the loop
                self.message = f"{type(e).__name__}: {e}" if not isinstance(e, QuadMjError) else str(e)
                fut.set_exception(e)
            self._dirty = True

    def _active(self) -> bool:
        return not self.paused and any(not tr.sim.done for tr in self._tracks)

    def _advance(self, n: int) -> int:
        """Step every running sim by ``n`` physics steps (one ``step`` call each); the clock
        advance. The chunk size never changes the flight (Simulation.step is chunk-free)."""
        k = self._clock
        w = time.perf_counter()
        for tr in self._tracks:
            sim = tr.sim
            if sim.status != "running":
                continue
            try:
                sim.step(n)
            except DivergenceError:  # the sim stops; its status says when and why
                self.message = f"{tr.label}: {sim.status}"
        self._clock = max(tr.sim.step_index for tr in self._tracks)
        if self._clock > k:
            self._step_cost = 0.7 * self._step_cost + 0.3 * (time.perf_counter() - w) / (self._clock - k)
        return self._clock - k

    def _harvest(self) -> None:
        """Trail points and plot rows from the log rows logged since the last call, one every
        ``SAMPLE_DT`` of sim time: the pictures do not depend on speed or chunking."""
        tracks = self._tracks
        n = max(tr.sim.n_logged for tr in tracks)
        i0 = self._next_row
        for tr in tracks:  # the newest logged position and reference (head of the trail, marker)
            m = tr.sim.n_logged
            if m:
                last = _log_rows(tr.sim, np.array([m - 1]))
                tr.tip, tr.ref = last["pos"][0], last["pos_ref"][0]
        if i0 >= n:
            return
        idx = np.arange(i0, n, self._row_stride)
        self._next_row = int(idx[-1]) + self._row_stride
        w = self._pbuf.shape[0]
        idx_plot = idx[-w:]
        block = np.zeros((len(idx_plot), self._pbuf.shape[1]))
        d = np.degrees
        for tr in tracks:
            m = tr.sim.n_logged
            if m == 0:
                continue
            rows = _log_rows(tr.sim, np.minimum(idx, m - 1))  # a stopped (diverged) sim holds its last row
            tr.pending.extend(rows["pos"][idx < m])
            r = {k: v[-len(idx_plot):] for k, v in rows.items()}
            if m == n:
                block[:, 0] = r["t"]
            c0, nu = tr.col0, tr.sim.airframe.nu
            block[:, c0 : c0 + 3] = r["pos"] - r["pos_ref"]
            att, att_ref = r["att"].copy(), r["att_ref"].copy()
            att[:, 2] = _wrap_array(att[:, 2])
            att_ref[:, 2] = _wrap_array(att_ref[:, 2])
            block[:, c0 + 3 : c0 + 6] = d(att)
            block[:, c0 + 6 : c0 + 9] = d(att_ref)
            block[:, c0 + 9 : c0 + 9 + nu] = r["thrust"]
        np.nan_to_num(block, copy=False, posinf=0.0, neginf=0.0)
        self._pbuf[(self._pn + np.arange(len(block))) % w] = block
        self._pn += len(block)

    def _loop(self) -> None:
        """The sim-loop thread: frames until :meth:`stop`; an unexpected error pauses the
        flight (and is shown) instead of ending the thread."""
        frame_dt = 1.0 / self.fps
        self._anchor = None
        frame_end = time.perf_counter()
        while not self._stop.is_set():
            t0 = time.perf_counter()
            frame_end += frame_dt  # a fixed schedule: overshoots of one frame are made up in the next
            if frame_end < t0 - frame_dt or frame_end > t0 + frame_dt:  # far behind (or a stall): restart it
                frame_end = t0 + frame_dt
            try:
                self._frame(t0, frame_end, frame_dt)
            except Exception as e:  # a bug must not take the server down with it
                traceback.print_exc()
                self.message = f"viewer error ({type(e).__name__}: {e}); paused"
                self.paused = True
                self._anchor = None
            if self._stop.wait(max(0.0, frame_end - time.perf_counter())):
                break

    def _frame(self, t0: float, frame_end: float, frame_dt: float) -> None:
        """One frame: apply actions, step what the clock owes (or, at max speed, until the
        frame's physics budget), harvest samples, push the scene, refresh plots and read-outs."""
        anchor = self._anchor  # (wall s, clock steps) of the speed schedule
        if self._drain():
            anchor = None
        if not self.paused and self._tracks and all(tr.sim.done for tr in self._tracks) and self.loop_at_end:
            self._do_reset()
            anchor = None
        active = self._active()
        if active:
            self._dirty = True
            # physics gets the frame minus what the last pushes took
            budget_end = frame_end - min(self._push_cost, 0.5 * frame_dt) - 5e-4
            if self._speed == math.inf:
                while self._active():
                    left = budget_end - time.perf_counter()
                    if left <= 0.0:
                        break
                    # few, large step() calls (each has a fixed cost), none running past the budget
                    self._advance(max(10, int(min(left, frame_dt / 3.0) / self._step_cost)))
            else:
                hz = self._tracks[0].sim.cfg.sim.physics_hz
                if anchor is None:
                    anchor = (t0, self._clock)
                target = anchor[1] + int((t0 - anchor[0]) * self._speed * hz)
                while self._clock < target and self._active():
                    left = budget_end - time.perf_counter()
                    if left <= 0.0:  # cannot keep up: drop the debt, fly as fast as it goes
                        anchor = (time.perf_counter(), self._clock)
                        break
                    self._advance(max(1, min(target - self._clock, int(left / self._step_cost) + 1)))
            self._harvest()
        self._anchor = anchor
        self._measure_rtf(active)
        tp = time.perf_counter()
        self._push(active)
        self._push_cost = 0.8 * self._push_cost + 0.2 * (time.perf_counter() - tp)

    def _measure_rtf(self, active: bool) -> None:
        now = time.perf_counter()
        if not active:
            self._rtf_mark = None
            self.rtf = 0.0
            return
        t = self.sim_time
        if self._rtf_mark is None:
            self._rtf_mark = (now, t)
        elif now - self._rtf_mark[0] >= 0.5:
            self.rtf = (t - self._rtf_mark[1]) / (now - self._rtf_mark[0])
            self._rtf_mark = (now, t)

    # ---- pushing to the browser --------------------------------------------------------
    def _push(self, active: bool) -> None:
        """Everything a frame sends, in one ``server.atomic()`` block (one wake-up of viser's
        thread): the scene update if anything moved, the plots and read-outs when due."""
        now = time.perf_counter()
        plots = now - self._t_plot >= 1.0 / PLOT_HZ and (active or self._pn_sent != self._pn)
        readout = None
        if now - self._t_readout >= 1.0 / READOUT_HZ:
            self._t_readout = now
            if now - self._t_metrics >= self._metrics_every:
                self._t_metrics = now
                self._update_metrics()
                # O(log length) each: keep them under ~1 % of the loop
                self._metrics_every = max(1.0, 100.0 * (time.perf_counter() - now))
            text = self._readout()
            if text != self._readout_sent:
                readout = self._readout_sent = text
        if not (self._dirty or plots or readout is not None):
            return
        with self._lock, self.server.atomic():
            if self._dirty:
                self._push_scene()
            if plots:
                self._t_plot = now
                self._send_plots()
            if readout is not None:
                self.gui["readout"].content = readout

    def _push_scene(self) -> None:
        """Poses, arrows, trails, the reference marker and the follow camera."""
        self._dirty = False
        for tr in self._tracks:
            pos, quat = tr.sim.vehicle_pose()
            tr.frame.position = pos
            tr.frame.wxyz = quat
            if tr.arrows is not None and self.show_thrust:
                tr.arrows.points = self._arrow_points(tr)
            self._push_trail(tr)
        ref = self._tracks[0].ref
        if ref is not None:
            self.nodes["/reference/point"].position = ref
        if self.follow:
            self._follow_cameras()
        self.frames_sent += 1

    def _push_trail(self, tr: _Track) -> None:
        """Commit full chunks of pending points as new nodes (dropping the oldest beyond
        TRAIL_POINTS) and redraw the head: last committed point -> pending -> newest position."""
        sc = self.server.scene
        if tr.last is None and tr.pending:
            tr.last = tr.pending.pop(0)
        if len(tr.pending) >= TRAIL_CHUNK:  # at most one new node per frame (many points at high speed)
            k = len(tr.pending) // TRAIL_CHUNK * TRAIL_CHUNK
            pts = np.array([tr.last, *tr.pending[:k]])
            del tr.pending[:k]
            name = f"/trails/{tr.index}/c{self._trail_seq}"
            self._trail_seq += 1
            h = sc.add_line_segments(name, _segments(pts), colors=tr.rgb, thickness=3.0, thickness_units="screen")
            self.nodes[name] = h
            tr.chunks.append((h, k))
            tr.n_trail += k
            tr.last = pts[-1]
            while tr.n_trail - tr.chunks[0][1] >= TRAIL_POINTS:  # drop whole old chunks ...
                old, k = tr.chunks.popleft()
                self.nodes.pop(old.name, None)
                old.remove()
                tr.n_trail -= k
            excess = tr.n_trail - TRAIL_POINTS
            if excess > 0:  # ... and trim the oldest one to keep exactly TRAIL_POINTS
                old, k = tr.chunks[0]
                old.points = np.asarray(old.points)[excess:]
                tr.chunks[0] = (old, k - excess)
                tr.n_trail -= excess
        if tr.last is None:  # nothing logged since the reset
            tr.head.points = np.zeros((1, 2, 3))
            return
        pts = np.array([tr.last, *tr.pending, tr.tip if tr.tip is not None else tr.last])
        tr.head.points = _segments(pts)

    def _follow_cameras(self) -> None:
        """Translate every client camera so it keeps looking at the vehicle(s)."""
        target = np.mean([tr.sim.vehicle_pose()[0] for tr in self._tracks], axis=0)
        now = time.perf_counter()
        for cid, client in list(self.server.get_clients().items()):
            if now - self._connected_at.get(cid, 0.0) < 1.0:  # let it apply the initial camera first
                continue
            try:
                cam = client.camera
                delta = target - np.asarray(cam.look_at)
                if float(np.linalg.norm(delta)) > 1e-3:
                    cam.position = np.asarray(cam.position) + delta  # moves look_at by delta too
            except (AssertionError, ValueError, RuntimeError):  # camera not reported yet / client gone
                continue

    def _send_plots(self) -> None:
        self._pn_sent = self._pn
        n, w = self._pn, self._pbuf.shape[0]
        if n == 0:
            data = np.zeros((1, self._pbuf.shape[1]))
        elif n <= w:
            data = self._pbuf[:n]
        else:
            i = n % w
            data = np.concatenate([self._pbuf[i:], self._pbuf[:i]])
        t = np.ascontiguousarray(data[:, 0])
        for h, cols in self._plots:
            h.data = (t, *(np.ascontiguousarray(data[:, c]) for c in cols))

    def _update_metrics(self) -> None:
        for tr in self._tracks:
            sim = tr.sim
            if sim.n_logged < 2:
                tr.metrics = {}
                continue
            md = sim.cfg.events.mass_drop
            log: dict[str, Any] = _log_rows(sim, slice(0, sim.n_logged))  # views: the shown metrics need only these
            log["ctrl_range"] = np.stack([sim.airframe.lo, sim.airframe.hi], axis=1)
            log["status"] = sim.status if sim.status != "running" else "incomplete"
            tr.metrics = compute_metrics(log, mass_drop_time=md.time if md.enabled else None)

    @staticmethod
    def _saturated(sim: Simulation, tol: float = 1e-6) -> bool:
        """Any actuator command at its limit now (the metrics' saturation test)."""
        u, af = sim.data.ctrl, sim.airframe
        return bool(np.any(u <= af.lo + tol) or np.any(u >= af.hi - tol))

    def _readout(self) -> str:
        """Markdown: sim time, RTF, and per vehicle RMSE so far, saturation, mass, status."""
        sims = self.sims
        dur = sims[0].cfg.sim.duration if sims else 0.0
        state = "paused" if self.paused else ("done" if not self._active() else "flying")
        spd = "max" if self._speed == math.inf else f"{self._speed:g}x"
        lines = [f"**t = {self.sim_time:.2f} s** / {dur:g} s · {state} · speed {spd} · RTF {self.rtf:.2f}", ""]

        def mm(v: Any) -> str:
            return "–" if v is None else f"{1000.0 * v:.1f}"

        lines += ["| | " + " | ".join(tr.label for tr in self._tracks) + " |",
                  "|---|" + "---|" * len(self._tracks)]
        rows = [
            ("RMSE x/y/z (mm)", lambda tr: "/".join(mm(tr.metrics.get(f"rmse_{a}")) for a in "xyz")),
            ("att. within 1° after r/p/y (s)", lambda tr: "/".join(
                "–" if tr.metrics.get(f"att_settle_1deg_{a}") is None else f"{tr.metrics[f'att_settle_1deg_{a}']:.2f}"
                for a in ("roll", "pitch", "yaw"))),
            ("saturated (%)", lambda tr: "–" if tr.metrics.get("saturation_fraction") is None
             else f"{100.0 * tr.metrics['saturation_fraction']:.1f}"),
            ("at a limit now", lambda tr: "yes" if self._saturated(tr.sim) else "no"),
            ("mass (kg)", lambda tr: f"{tr.sim.mass:.3f}"),
            ("status", lambda tr: tr.sim.status),
        ]
        for name, fn in rows:
            lines.append(f"| {name} | " + " | ".join(fn(tr) for tr in self._tracks) + " |")
        if self.message:
            lines += ["", f"⚠ {self.message}"]
        lines += ["", "RMSE over t ≥ 2 s, settling before the drop, as `quad-mj run`."]
        return "\n".join(lines)


def serve(cfg: Config, host: str = "127.0.0.1", port: int = 8080, *, checked: bool = False) -> None:
    """Serve the viewer of ``cfg`` at http://host:port until Ctrl-C (prints the URL).

    Unless ``checked`` (the CLI did it), the address, the config and the model are checked
    first (:func:`quad_mj.apps.viewer_args.check_address`), so a bad one is a one-line
    QuadMjError before any server starts.
    """
    if not checked:
        import sys

        from quad_mj.apps.viewer_args import check_address, exposure_warning

        loopback = check_address(host, port)
        Simulation(cfg)
        if not loopback:
            print(exposure_warning(host, port), file=sys.stderr, flush=True)
    app = ViewerApp(cfg, host=host, port=port)
    app.start()
    print(f"quad-mj viewer: http://{host}:{app.port}", flush=True)
    if host in ("0.0.0.0", "::"):
        print(f"  (listening on all interfaces: open http://<this-host>:{app.port})", flush=True)
    try:
        while app.running:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        app.stop()


def _main(argv: Sequence[str] | None = None) -> None:
    """``python -m quad_mj.apps.viewer [CONFIG] [--host H] [--port N] [--set k=v ...]`` (the CLI's stand-in)."""
    import argparse

    p = argparse.ArgumentParser(prog="quad_mj.apps.viewer", description=__doc__.split("\n")[0])
    p.add_argument("config", nargs="?")
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, default=8080)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    a = p.parse_args(argv)
    serve(load_config(a.config, a.set), host=a.host, port=a.port)


if __name__ == "__main__":
    _main()
