"""The viewer's 3-D scene (:class:`Scene`): vehicles, thrust arrows, trails, the reference, the camera.

Scene tree (viser world frame = MuJoCo world frame, z up, metres)::

    /grid                 floor grid
    /reference/path       the whole reference trajectory (sent once per reset)
    /reference/point      the reference position now
    /vehicles/<i>         frame node at the vehicle body pose, body axes toggled
    /vehicles/<i>/mesh<k> the airframe's own MJCF geoms, one mesh per colour, body frame
    /vehicles/<i>/thrust  one arrow per rotor along its axis, length ~ thrust
    /trails/<i>/c<n>      committed trail chunks (oldest removed beyond TRAIL_POINTS)
    /trails/<i>/head      the trail from the last chunk to the vehicle, updated each frame
    /wind                 the air velocity at the vehicle: an arrow from WIND_HEIGHT above it along
                          the air's motion, WIND_SCALE m per m/s; hidden in calm air

Handles are created and removed under :attr:`Scene.lock`, which the frame's push also holds.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

import numpy as np
import trimesh
import viser

from quad_mj.analysis.figures import CONTROLLER_COLORS
from quad_mj.sim.simulation import Simulation
from quad_mj.vehicle.scene_mesh import vehicle_meshes

from .track import SAMPLE_DT, Track, rgb

__all__ = ["Scene", "TRAIL_POINTS", "TRAIL_CHUNK", "WIND_SCALE", "WIND_HEIGHT", "wind_arrow"]

TRAIL_POINTS = 4000
"""Most trail points kept per vehicle (older chunks are removed)."""
TRAIL_CHUNK = 25
"""Trail points per committed chunk node (a multiple of it when a frame brings more)."""

WIND_SCALE = 0.1
"""Length of the wind arrow, m per m/s of air speed."""
WIND_HEIGHT = 0.4
"""Height of the wind arrow's tail above the vehicle (the midpoint of several), m."""

_ARROW_RGB = (255, 150, 20)
_WIND_RGB = (0, 175, 200)  # cyan: apart from the trails' colours


def wind_arrow(tracks: list[Track]) -> np.ndarray | None:
    """(1, 2, 3) the wind arrow, world m: WIND_HEIGHT above the vehicles' midpoint -> + air velocity
    (``Simulation.air_velocity``, the instantaneous air with turbulence and gusts) x WIND_SCALE;
    None in calm air (or without drag, where the air does not act)."""
    v = tracks[0].sim.air_velocity()
    if float(np.linalg.norm(v)) < 1e-6:
        return None
    tail = np.mean([tr.sim.vehicle_pose()[0] for tr in tracks], axis=0) + (0.0, 0.0, WIND_HEIGHT)
    return np.array([[tail, tail + WIND_SCALE * v]])


def _segments(points: np.ndarray) -> np.ndarray:
    """(N, 3) polyline -> (N-1, 2, 3) line segments."""
    return np.stack([points[:-1], points[1:]], axis=1)


class Scene:
    """The scene nodes of a viser server, and the view toggles (follow camera, body axes, thrust arrows)."""

    def __init__(self, server: viser.ViserServer) -> None:
        self.server = server
        self.nodes: dict[str, Any] = {}
        """Scene-node handles by scene path (the static ones and the current vehicles/trails)."""
        self.lock = threading.Lock()
        """Guards handle creation/removal vs. the scene push."""
        self.follow = False
        self.show_axes = False
        self.show_thrust = True
        self.dirty = True
        """Something moved or changed since the last :meth:`push`."""
        self.frames_sent = 0
        """Scene updates pushed so far."""
        self._mesh_cache: dict[tuple[str, int], list[trimesh.Trimesh]] = {}
        self._trail_seq = 0
        self._initial_view: tuple[tuple[float, ...], tuple[float, ...]] | None = None
        self._connected_at: dict[int, float] = {}
        server.on_client_connect(lambda c: self._connected_at.__setitem__(c.client_id, time.perf_counter()))
        server.on_client_disconnect(lambda c: self._connected_at.pop(c.client_id, None))
        sc = server.scene
        sc.set_up_direction("+z")
        sc.configure_default_lights(enabled=True, cast_shadow=False)
        self.wind = self._add_node("/wind", sc.add_arrows(
            "/wind", np.array([[[0.0, 0.0, 0.0], [0.0, 0.0, 1e-3]]]), colors=_WIND_RGB, shaft_radius=0.012,
            head_radius=0.035, head_length=0.08, visible=False))
        """The wind arrow's handle (:func:`wind_arrow`)."""

    def _add_node(self, name: str, handle: Any) -> Any:
        self.nodes[name] = handle
        return handle

    # ---- vehicles ----------------------------------------------------------------------
    def _meshes(self, sim: Simulation) -> list[trimesh.Trimesh]:
        """The airframe's meshes in its body frame (cached per MJCF file and body)."""
        af = sim.airframe
        key = (af.source, af.body_id)
        if key not in self._mesh_cache:
            self._mesh_cache[key] = vehicle_meshes(sim.model, af.body_id)
        return self._mesh_cache[key]

    def _span(self, sim: Simulation) -> float:
        """Vehicle size, m: the farthest rotor (or mesh vertex) from the body origin."""
        r = max((float(np.linalg.norm(ro.position)) for ro in sim.airframe.rotors), default=0.0)
        for m in self._meshes(sim):
            r = max(r, float(np.linalg.norm(m.vertices, axis=1).max()))
        return r if r > 0 else 0.2

    def add_track(self, tr: Track) -> None:
        """The vehicle's frame, meshes, thrust arrows and trail head (call under :attr:`lock`)."""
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

    def remove_track(self, tr: Track) -> None:
        """Remove every node of the vehicle and its trail (call under :attr:`lock`)."""
        for prefix in (f"/vehicles/{tr.index}", f"/trails/{tr.index}"):
            for name in [n for n in self.nodes if n == prefix or n.startswith(prefix + "/")]:
                del self.nodes[name]
        tr.frame.remove()  # children go with it
        tr.head.remove()
        while tr.chunks:
            tr.chunks.popleft()[0].remove()

    def clear_trail(self, tr: Track) -> None:
        """Remove the committed trail chunks and forget the samples (call under :attr:`lock`)."""
        while tr.chunks:
            h, _ = tr.chunks.popleft()
            self.nodes.pop(h.name, None)
            h.remove()
        tr.clear_samples()

    def _arrow_points(self, tr: Track) -> np.ndarray:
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

    def set_axes(self, tracks: list[Track], on: bool) -> None:
        self.show_axes = on
        for tr in tracks:
            tr.frame.show_axes = on

    def set_thrust(self, tracks: list[Track], on: bool) -> None:
        self.show_thrust = on
        for tr in tracks:
            if tr.arrows is not None:
                tr.arrows.visible = on

    # ---- the reference, the floor and the initial camera -------------------------------
    def send_reference(self, sim: Simulation) -> None:
        """The whole reference path of ``sim``, the current-reference marker, the floor grid and
        the initial camera (call under :attr:`lock`)."""
        sc = self.server.scene
        dur = sim.cfg.sim.duration
        n = int(min(4000, max(200, dur / SAMPLE_DT))) + 1
        pts = sim.reference.sample_array(np.linspace(0.0, dur, n))[:, :3]
        path = _segments(pts)
        self._add_node("/reference/path", sc.add_line_segments(
            "/reference/path", path, colors=rgb(CONTROLLER_COLORS["reference"]), thickness=2.0,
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

    def reset_marker(self, sim: Simulation) -> None:
        """Put the current-reference marker at ``sim``'s reference at t = 0 (call under :attr:`lock`)."""
        if "/reference/point" in self.nodes:
            self.nodes["/reference/point"].position = sim.reference.sample_array(np.zeros(1))[0, :3]

    # ---- the frame's update ------------------------------------------------------------
    def push(self, tracks: list[Track]) -> None:
        """Poses, arrows, trails, the reference marker and the follow camera (under :attr:`lock`,
        inside the frame's ``server.atomic()`` block)."""
        self.dirty = False
        for tr in tracks:
            pos, quat = tr.sim.vehicle_pose()
            tr.frame.position = pos
            tr.frame.wxyz = quat
            if tr.arrows is not None and self.show_thrust:
                tr.arrows.points = self._arrow_points(tr)
            self._push_trail(tr)
        self._push_wind(tracks)
        ref = tracks[0].ref
        if ref is not None:
            self.nodes["/reference/point"].position = ref
        if self.follow:
            self._follow_cameras(tracks)
        self.frames_sent += 1

    def _push_wind(self, tracks: list[Track]) -> None:
        """The wind arrow at the vehicle(s) now, or hidden in calm air."""
        pts = wind_arrow(tracks)
        if pts is None:
            if self.wind.visible:
                self.wind.visible = False
            return
        self.wind.points = pts
        self.wind.visible = True

    def _push_trail(self, tr: Track) -> None:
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

    def _follow_cameras(self, tracks: list[Track]) -> None:
        """Translate every client camera so it keeps looking at the vehicle(s)."""
        target = np.mean([tr.sim.vehicle_pose()[0] for tr in tracks], axis=0)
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
