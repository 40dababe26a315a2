"""The viewer's sim loop (:class:`SimLoop`): the one thread that steps MuJoCo, and what each frame sends.

* **One thread touches MuJoCo.** GUI callbacks (viser's thread pool) and the app's public
  helpers only put an action on a thread-safe queue (:meth:`SimLoop.enqueue`); this thread
  drains it between physics chunks, so MjData and MuJoCo's process-global control callback
  are only ever used from here.
* **Physics decoupled from rendering.** Each frame (``fps``, default 40 Hz) steps as many
  physics steps as the wall clock owes at the chosen speed, or at ``max`` as many as fit the
  frame minus the measured cost of a push, in a few large ``Simulation.step(n)`` calls; then
  it polls the new log rows for trail and plot samples (one every ``SAMPLE_DT`` of sim time,
  so the pictures do not depend on the speed) and pushes the scene, the plots and the
  read-out in one ``server.atomic()`` block.
"""

from __future__ import annotations

import concurrent.futures
import math
import queue
import threading
import time
import traceback
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from quad_mj.errors import DivergenceError, QuadMjError

from .readout import Readout
from .track import log_rows

if TYPE_CHECKING:
    import viser

    from .actions import Actions

__all__ = ["SimLoop"]


class SimLoop:
    """The frame loop of ``actions``' flight in a background thread, its action queue and its pacing
    state: it steps the sims, pushes the scene at ``fps`` Hz of wall time on ``server`` and hands
    the read-out's markdown to ``show_readout``."""

    def __init__(self, actions: Actions, server: viser.ViserServer, fps: float,
                 show_readout: Callable[[str], None]) -> None:
        self.actions = actions
        self.server = server
        self.fps = float(fps)
        self.show_readout = show_readout
        self.rtf = 0.0
        """Measured real-time factor (sim s per wall s) over the last ~0.5 s of flight; 0 when idle."""
        self.readout = Readout()
        self._actions: queue.SimpleQueue[tuple[Callable[[], Any], concurrent.futures.Future]] = queue.SimpleQueue()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._clock = 0  # physics steps since the last reset (max over the sims)
        self._row_stride = 1  # log rows per trail/plot sample
        self._next_row = 0  # log row of the next trail/plot sample
        self._step_cost = 2e-5  # wall s per physics step (all sims), measured
        self._push_cost = 2e-3  # wall s of one scene push + GUI refresh, measured
        self._rtf_mark: tuple[float, float] | None = None
        self.compiling = False
        """True while the loop thread compiles a step (the first run of a combination on this machine)."""
        self._anchor: tuple[float, int] | None = None

    # ---- thread and queue --------------------------------------------------------------
    @property
    def running(self) -> bool:
        """The loop thread is alive."""
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> None:
        """Run the loop in a background (daemon) thread (no-op if it runs)."""
        if self.running:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="quad-mj-viewer", daemon=True)
        self._thread.start()

    def stop(self, timeout: float) -> None:
        """End the thread (after its current chunk) and cancel whatever is still queued. A compile
        in progress is not waited for (it cannot be interrupted and may take a minute): the thread
        is a daemon, and what it compiles is cached only once complete."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(0.5 if self.compiling else timeout)
        self._thread = None
        while True:
            try:
                _, fut = self._actions.get_nowait()
            except queue.Empty:
                break
            fut.cancel()

    def enqueue(self, action: Callable[[], Any], fut: concurrent.futures.Future) -> None:
        """Run ``action()`` on the loop thread between physics chunks; its result goes to ``fut``."""
        self._actions.put((action, fut))

    def _drain(self) -> bool:
        """Apply every queued action; True if any ran."""
        app = self.actions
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
                app.message = f"{type(e).__name__}: {e}" if not isinstance(e, QuadMjError) else str(e)
                fut.set_exception(e)
            app.scene.dirty = True

    # ---- pacing and stepping -----------------------------------------------------------
    def restart(self, row_stride: int) -> None:
        """The flight went back to t = 0: clock, sampling (``row_stride`` log rows per sample), RTF, metrics."""
        self._row_stride = row_stride
        self._next_row = 0
        self._clock = 0
        self._rtf_mark = None
        self.readout.reset()

    def active(self) -> bool:
        """Not paused and some vehicle still flying."""
        return self.actions.active()

    def _advance(self, n: int) -> int:
        """Step every running sim by ``n`` physics steps (one ``step`` call each); the clock
        advance. The chunk size never changes the flight (Simulation.step is chunk-free)."""
        app = self.actions
        self._compile_first()
        if self._stop.is_set():  # stopped while it compiled: no flight after the stop
            return 0
        k = self._clock
        w = time.perf_counter()
        for tr in app.tracks:
            sim = tr.sim
            if sim.status != "running":
                continue
            try:
                sim.step(n)
            except DivergenceError:  # the sim stops; its status says when and why
                app.message = f"{tr.label}: {sim.status}"
        self._clock = max(tr.sim.step_index for tr in app.tracks)
        if self._clock > k:
            self._step_cost = 0.7 * self._step_cost + 0.3 * (time.perf_counter() - w) / (self._clock - k)
        return self._clock - k

    def _compile_first(self) -> None:
        """Compile (or load) the sims' steps before their first physics step; a compile (first run
        on this machine of these controllers and effects) is said in the read-out while it lasts,
        instead of a flight that seems stuck at t = 0."""
        app = self.actions
        fresh = [tr.sim for tr in app.tracks if tr.sim.needs_compile]
        if fresh:
            keep = app.message
            secs = sum(sim.compile_estimate() for sim in fresh)
            app.message = f"compiling the controller (first run only, about {secs:.0f} s)"
            self.readout.due_now()
            self._push(False)
            self.compiling = True
            try:
                for sim in fresh:
                    sim.compile()
            finally:
                self.compiling = False
            app.message = keep
            self.readout.due_now()
        for tr in app.tracks:  # the cached ones load in well under a second
            tr.sim.compile()

    def _harvest(self) -> None:
        """Trail points and plot rows from the log rows logged since the last call, one every
        ``SAMPLE_DT`` of sim time: the pictures do not depend on speed or chunking."""
        tracks, plots = self.actions.tracks, self.actions.plots
        n = max(tr.sim.n_logged for tr in tracks)
        i0 = self._next_row
        for tr in tracks:  # the newest logged position and reference (head of the trail, marker)
            m = tr.sim.n_logged
            if m:
                last = log_rows(tr.sim, np.array([m - 1]))
                tr.tip, tr.ref = last["pos"][0], last["pos_ref"][0]
        if i0 >= n:
            return
        idx = np.arange(i0, n, self._row_stride)
        self._next_row = int(idx[-1]) + self._row_stride
        idx_plot = idx[-plots.window:]
        block = plots.new_block(len(idx_plot))
        for tr in tracks:
            m = tr.sim.n_logged
            if m == 0:
                continue
            rows = log_rows(tr.sim, np.minimum(idx, m - 1))  # a stopped (diverged) sim holds its last row
            tr.pending.extend(rows["pos"][idx < m])
            plots.fill(block, tr, {k: v[-len(idx_plot):] for k, v in rows.items()}, with_time=m == n)
        plots.append(block)

    def _run(self) -> None:
        """The loop thread: frames until :meth:`stop`; an unexpected error pauses the flight
        (and is shown) instead of ending the thread."""
        app = self.actions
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
                app.message = f"viewer error ({type(e).__name__}: {e}); paused"
                app.paused = True
                self._anchor = None
            if self._stop.wait(max(0.0, frame_end - time.perf_counter())):
                break

    def _frame(self, t0: float, frame_end: float, frame_dt: float) -> None:
        """One frame: apply actions, step what the clock owes (or, at max speed, until the
        frame's physics budget), harvest samples, push the scene, refresh plots and read-outs."""
        app = self.actions
        anchor = self._anchor  # (wall s, clock steps) of the speed schedule
        if self._drain():
            anchor = None
        if not app.paused and app.tracks and all(tr.sim.done for tr in app.tracks) and app.loop_at_end:
            app.reset_now()
            anchor = None
        active = self.active()
        if active:
            app.scene.dirty = True
            # physics gets the frame minus what the last pushes took
            budget_end = frame_end - min(self._push_cost, 0.5 * frame_dt) - 5e-4
            if app.speed == math.inf:
                while self.active():
                    left = budget_end - time.perf_counter()
                    if left <= 0.0:
                        break
                    # few, large step() calls (each has a fixed cost), none running past the budget
                    self._advance(max(10, int(min(left, frame_dt / 3.0) / self._step_cost)))
            else:
                hz = app.tracks[0].sim.cfg.sim.physics_hz
                if anchor is None:
                    anchor = (t0, self._clock)
                target = anchor[1] + int((t0 - anchor[0]) * app.speed * hz)
                while self._clock < target and self.active():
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
        t = self.actions.sim_time
        if self._rtf_mark is None:
            self._rtf_mark = (now, t)
        elif now - self._rtf_mark[0] >= 0.5:
            self.rtf = (t - self._rtf_mark[1]) / (now - self._rtf_mark[0])
            self._rtf_mark = (now, t)

    # ---- pushing to the browser --------------------------------------------------------
    def _push(self, active: bool) -> None:
        """Everything a frame sends, in one ``server.atomic()`` block (one wake-up of viser's
        thread): the scene update if anything moved, the plots and read-outs when due."""
        app = self.actions
        scene, plots = app.scene, app.plots
        now = time.perf_counter()
        plots_due = plots.due(now, active)
        readout = self.readout.poll(now, app, self.rtf)
        if not (scene.dirty or plots_due or readout is not None):
            return
        with scene.lock, self.server.atomic():
            if scene.dirty:
                scene.push(app.tracks)
            if plots_due:
                plots.send(now)
            if readout is not None:
                self.show_readout(readout)
