"""The viewer app (:class:`ViewerApp`): one viser server, the flight(s) it shows, and their lifecycle.

The app only composes; every dependency points one way (app -> panel, loop -> actions):

* :class:`~.actions.Actions` owns the state (settings, the flying :class:`~.track.Track` s,
  pause, speed, the message) and every change to it, on the loop thread;
* :class:`~.commands.Commands` (which the app is) queues those changes from any thread and
  returns a Future; the panel's callbacks call it;
* :class:`~.panel.Panel` draws the GUI and shows what Actions applied (its hooks);
* :class:`~.loop.SimLoop` runs the queue, steps the sims and pushes the scene (:mod:`.scene`)
  and the plots (:mod:`.plots`).

:func:`serve` runs one app until Ctrl-C.
"""

from __future__ import annotations

import concurrent.futures
import sys
import time
import warnings
from collections.abc import Callable
from typing import Any

import viser

from quad_mj.config import Config
from quad_mj.errors import QuadMjError
from quad_mj.sim.simulation import Simulation

from .actions import Actions
from .commands import Commands
from .loop import SimLoop
from .panel import Panel
from .plots import Plots
from .scene import Scene
from .settings import Settings
from .track import Track

__all__ = ["ViewerApp", "serve"]


def _ignore_undelivered_gui_updates() -> None:
    """Silence viser's "Queued a GuiUpdate on a closed connection": a GUI value set while the server
    closes is never delivered, which is what stopping means."""
    warnings.filterwarnings("ignore", message="Queued a GuiUpdate", category=UserWarning)


class ViewerApp(Commands):
    """A viser server showing live flight(s) of quad-mj.

    Args:
      cfg: the run configuration (as for ``quad-mj run``).
      host, port: where to listen; ``port=0`` picks a free port (see :attr:`port`).
      fps: scene update rate, Hz of wall time.
      speed: initial speed factor (sim s per wall s; ``math.inf`` = as fast as it goes).
      loop_at_end: reset and fly again when the run reaches ``sim.duration``.
      paused: start paused (the loop then steps nothing until :meth:`resume`).

    Call :meth:`start` to run the sim loop in a background thread, :meth:`stop` to end
    it and the server. Every request (:class:`~.commands.Commands`: :meth:`reset`,
    :meth:`set_wind`, ...) returns a Future that completes once the loop thread has applied it.
    """

    def __init__(self, cfg: Config, host: str = "127.0.0.1", port: int = 0, *, fps: float = 40.0,
                 speed: float = 1.0, loop_at_end: bool = False, paused: bool = False) -> None:
        self.host = host
        self.fps = float(fps)
        from quad_mj.serving import quiet_bad_clients

        quiet_bad_clients()  # junk on the websocket: one line per bad client, not a traceback
        self.server = viser.ViserServer(host=host, port=port, label="quad-mj", verbose=False)
        self.port: int = self.server.get_port()
        if port and self.port != int(port):  # the real bind failed (another viewer took the port since
            self.server.stop()  # check_address): viser moved on to the next port; refuse as check_address does
            raise QuadMjError(f"--port {port}: already in use on {host}")
        self._stopped = False
        self.scene = Scene(self.server)
        self.nodes: dict[str, Any] = self.scene.nodes
        """Scene-node handles by scene path (the static ones and the current vehicles/trails)."""
        self.actions = a = Actions(cfg, self.scene, speed=speed, paused=paused, loop_at_end=loop_at_end)
        self.loop = SimLoop(a, self.server, self.fps, self._show_readout)
        self.panel = Panel(self.server.gui, self, a)
        self.gui: dict[str, Any] = self.panel.controls
        """GUI handles by label."""
        a.plots = self.plots = Plots(self.server, self.panel.plot_folder)
        a.on_settings, a.on_view, a.on_restart = self.panel.sync, self.panel.show_view, self.loop.restart
        a.rebuild()

    def _show_readout(self, text: str) -> None:
        self.gui["readout"].content = text

    # ---- read-outs (the state is the actions') -----------------------------------------
    @property
    def cfg(self) -> Config:
        return self.actions.cfg

    @property
    def sims(self) -> list[Simulation]:
        return self.actions.sims

    @property
    def tracks(self) -> list[Track]:
        """The flying vehicles, one per Simulation of :attr:`sims`."""
        return self.actions.tracks

    @property
    def message(self) -> str:
        """The last error or notice shown in the GUI (a bad setting, a divergence)."""
        return self.actions.message

    @property
    def paused(self) -> bool:
        return self.actions.paused

    @property
    def loop_at_end(self) -> bool:
        return self.actions.loop_at_end

    @property
    def sim_time(self) -> float:
        """Simulated time of the flight now, s (the furthest of the sims)."""
        return self.actions.sim_time

    @property
    def speed(self) -> float:
        """Speed factor, sim s per wall s (``math.inf``: max)."""
        return self.actions.speed

    @property
    def settings(self) -> Settings:
        """What the GUI can change, as applied now (read only: change it with the requests)."""
        return self.actions.settings

    @property
    def side_by_side(self) -> bool:
        return self.actions.settings.side_by_side

    @property
    def state(self) -> str:
        """"paused", "done" (every vehicle's run ended) or "flying"."""
        return self.actions.state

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
        # set first: a loop thread still compiling, which stop() does not wait for, may set a GUI value
        _ignore_undelivered_gui_updates()
        self.loop.stop(timeout)  # fails whatever is still queued
        self.server.stop()

    def enqueue(self, action: Callable[[], Any]) -> concurrent.futures.Future:
        """Run ``action()`` on the loop thread between physics chunks; a Future of its result."""
        fut: concurrent.futures.Future = concurrent.futures.Future()
        if self._stopped:
            fut.cancel()
        else:
            self.loop.enqueue(action, fut)
        return fut

    def reset_now(self) -> None:
        """Back to t = 0 now (loop thread only: from elsewhere call :meth:`reset`)."""
        self.actions.reset_now()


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
    # from the start as well: under load the signalled viewer still printed viser's line once stop() had
    # set the filter (one cause that fits: another thread's warnings.catch_warnings(), begun before it,
    # restoring the filters it saved; not confirmed)
    _ignore_undelivered_gui_updates()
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
