"""Live browser viewer of a quad-mj flight (``quad-mj view``), built on viser.

One :class:`ViewerApp` owns a viser server and the :class:`~quad_mj.sim.simulation.Simulation`
(s) it flies. The design follows mjlab's viewer; one module per part:

* ``app.py``       :class:`ViewerApp`, the composition: server, scene, panel, loop, lifecycle;
                   :func:`serve` (what ``quad-mj view`` runs).
* ``actions.py``   the state (settings, vehicles, pause, speed, message) and every change to
                   it, on the loop thread; it imports neither the panel nor the loop.
* ``commands.py``  the requests any thread may make (each queues one action, returns a Future);
                   ViewerApp is one, and the panel's callbacks call them.
* ``loop.py``      the sim-loop thread, the only one that touches MuJoCo: the action queue,
                   pacing (speed 0.1x .. 10x or max), stepping, polling the log, the frame push.
* ``scene.py``     the 3-D scene: vehicle meshes and frames, thrust arrows, trails, the
                   reference path and marker, the floor grid, the follow camera.
* ``panel.py``     the GUI controls, wired to the commands, showing the actions' state.
* ``plots.py``     the live uPlot charts (position error, attitude, actuator commands).
* ``readout.py``   the read-out: sim time, RTF, metrics per vehicle.
* ``track.py``     one flying vehicle (its Simulation, handles, samples) and the log polling.
* ``settings.py``  what the GUI can change, and the per-vehicle configs it means.

Every import points one way: app -> panel, loop, commands -> actions -> scene, plots, track,
settings (a test checks that no module imports the app or a module that imports it, also for
type hints). The startup checks of ``--host``/``--port`` are :mod:`quad_mj.serving` (imported
before anything heavy; ``quad_mj.gym``'s ``watch()`` shares them).

**Same flight as ``quad-mj run``.** The viewer builds the Simulation from the same config
and only chooses how many steps each ``step(n)`` call takes; the flight does not depend on
the chunking (``tests/integration/test_viewer.py`` checks it bit for bit). It uses only the public API
of :class:`~quad_mj.sim.simulation.Simulation`.

A browser that connects later receives the whole current scene from viser; clients
closing change nothing (the loop never waits for a client).

The names below are loaded on first use, so ``quad_mj.serving`` imports no viser.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from quad_mj.vehicle.scene_mesh import vehicle_meshes

    from .app import ViewerApp, serve
    from .plots import PLOT_HZ, PLOT_WINDOW
    from .readout import READOUT_HZ
    from .scene import TRAIL_CHUNK, TRAIL_POINTS
    from .settings import SIDE_BY_SIDE, SPEEDS, Settings
    from .track import SAMPLE_DT

__all__ = ["ViewerApp", "serve", "vehicle_meshes", "SPEEDS", "SIDE_BY_SIDE", "Settings", "SAMPLE_DT",
           "TRAIL_POINTS", "TRAIL_CHUNK", "PLOT_WINDOW", "PLOT_HZ", "READOUT_HZ"]

_HOME = {
    "ViewerApp": ".app", "serve": ".app", "vehicle_meshes": "quad_mj.vehicle.scene_mesh",
    "SPEEDS": ".settings", "SIDE_BY_SIDE": ".settings", "Settings": ".settings", "SAMPLE_DT": ".track",
    "TRAIL_POINTS": ".scene", "TRAIL_CHUNK": ".scene", "PLOT_WINDOW": ".plots", "PLOT_HZ": ".plots",
    "READOUT_HZ": ".readout",
}
"""Public name -> the module defining it (constants are read from there, so patch them there)."""


def __getattr__(name: str) -> Any:
    if name in _HOME:
        return getattr(importlib.import_module(_HOME[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
