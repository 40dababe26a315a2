"""Watch a running env in the browser: the vehicle's pose and the reference, streamed to viser.

``env.unwrapped.watch(port=8080)`` starts a viser server with the airframe's meshes
(:func:`quad_mj.vehicle.scene_mesh.vehicle_meshes`), the episode's reference path and the current
reference point; every env step then calls :meth:`Watcher.tick`, which pushes the pose at
most ``fps`` times per wall-clock second (so a fast training loop pays one clock read per
step). Meshes are sent once; a new episode resends only the path.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import viser

from quad_mj.errors import ConfigError, QuadMjError
from quad_mj.vehicle.scene_mesh import vehicle_meshes

__all__ = ["Watcher", "check_watch_args", "MAX_FPS"]

MAX_FPS = 1000.0
"""Highest pose rate ``watch()`` takes, Hz (a browser draws at most its screen's rate)."""


def check_watch_args(host: Any, port: Any, fps: Any) -> None:
    """Check ``watch()``'s arguments before any server starts (viser hangs on a bad port or host).

    Raises:
      ConfigError: a port not an integer in 0..65535 or in use, a host not of this machine, an
        fps not a finite rate in (0, MAX_FPS] Hz; one line.
    """
    from quad_mj.serving import check_address

    ok = isinstance(fps, (int, float, np.integer, np.floating)) and not isinstance(fps, bool)
    if not (ok and math.isfinite(fps) and 0 < fps <= MAX_FPS):
        raise ConfigError(f"watch(): fps: must be a finite rate in (0, {MAX_FPS:g}] Hz, got {fps!r}")
    try:
        check_address(host, port, prefix="watch(): ")
    except QuadMjError as e:
        raise ConfigError(str(e)) from None


class Watcher:
    """The viser stream of one env (see the module docstring)."""

    def __init__(self, env: Any, host: str = "127.0.0.1", port: int = 0, fps: float = 30.0) -> None:
        check_watch_args(host, port, fps)
        from quad_mj.serving import quiet_bad_clients

        quiet_bad_clients()
        self.env = env
        self.server = viser.ViserServer(host=host, port=port, label="quad-mj gym", verbose=False)
        self.port: int = self.server.get_port()
        if port and self.port != int(port):  # viser moves on to the next port when the bind fails
            self.server.stop()
            raise ConfigError(f"watch(): port {port}: already in use on {host}")
        self.url = f"http://{host}:{self.port}"
        self.period = 1.0 / fps
        self._last = -np.inf
        self.pushes = 0
        """Pose updates sent so far."""
        sc = self.server.scene
        sc.set_up_direction("+z")
        sc.add_grid("/grid", width=8.0, height=8.0, cell_size=0.5, section_size=1.0, shadow_opacity=0.0)
        sim = env.sim
        if sim is None:
            raise RuntimeError("watch: call reset() first")
        self.vehicle = sc.add_frame("/vehicle", show_axes=True, axes_length=0.3, axes_radius=0.006)
        for k, m in enumerate(vehicle_meshes(sim.model, env.airframe.body_id)):
            sc.add_mesh_trimesh(f"/vehicle/mesh{k}", m, cast_shadow=False)
        self.point = sc.add_icosphere("/reference/point", radius=0.03, color=(200, 30, 30), cast_shadow=False)
        self.path: Any = None
        self.new_episode()

    def new_episode(self) -> None:
        """Send the episode's reference path and the initial pose."""
        pts = self.env._refs[:, :3]
        step = max(1, len(pts) // 2000)
        p = pts[::step]
        seg = np.stack([p[:-1], p[1:]], axis=1) if len(p) > 1 else np.zeros((1, 2, 3))
        if self.path is not None:
            self.path.remove()
        self.path = self.server.scene.add_line_segments("/reference/path", seg, colors=(90, 90, 90), thickness=2.0)
        self.push()

    def tick(self) -> None:
        """Push the pose if the last push is older than 1/fps s (wall clock)."""
        now = time.perf_counter()
        if now - self._last >= self.period:
            self._last = now
            self.push()

    def push(self) -> None:
        """Send the vehicle's pose (body frame origin, wxyz) and the reference point now."""
        env = self.env
        qa = env.airframe.qpos_adr
        q = env._qpos
        with self.server.atomic():
            self.vehicle.position = np.asarray(q[qa : qa + 3], dtype=float)
            self.vehicle.wxyz = np.asarray(q[qa + 3 : qa + 7], dtype=float)
            self.point.position = np.asarray(env.reference_row()[:3], dtype=float)
        self.pushes += 1

    def stop(self) -> None:
        self.server.stop()
