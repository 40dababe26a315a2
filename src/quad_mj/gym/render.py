"""RGB frames of an env's vehicle with ``mujoco.Renderer`` (needs an OpenGL backend).

MuJoCo picks the backend from ``MUJOCO_GL`` when it is first imported: ``egl`` (a GPU or
Mesa's EGL) or ``osmesa`` (software) render without a display; the default (``glfw``)
needs one. The frame is drawn from a private ``MjData`` (the simulation's is never touched)
with a camera that follows the vehicle, and the reference point as a small red sphere.
"""

from __future__ import annotations

import os

import mujoco
import numpy as np

from quad_mj.airframe import Airframe

__all__ = ["Frames"]


class Frames:
    """A renderer for one airframe's model: :meth:`frame` returns (height, width, 3) uint8."""

    def __init__(self, model: mujoco.MjModel, airframe: Airframe, height: int, width: int) -> None:
        try:
            self.renderer = mujoco.Renderer(model, height, width)
        except Exception as e:
            gl = os.environ.get("MUJOCO_GL", "<unset: glfw>")
            raise RuntimeError(f"render: no OpenGL context with MUJOCO_GL={gl} ({type(e).__name__}: "
                               f"{' '.join(str(e).split())}); set MUJOCO_GL=egl or osmesa before importing "
                               "mujoco") from None
        self.data = mujoco.MjData(model)
        self.airframe = airframe
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.distance = max(1.5, 12.0 * max(float(np.linalg.norm(r.position)) for r in airframe.rotors))
        self.camera.azimuth, self.camera.elevation = -130.0, -20.0

    def frame(self, model: mujoco.MjModel, qpos: np.ndarray, state: np.ndarray, ref: np.ndarray) -> np.ndarray:
        """The frame for the simulation's qpos; state (20,) and ref (12,) in slot order."""
        d = self.data
        d.qpos[:] = qpos
        mujoco.mj_forward(model, d)
        self.camera.lookat[:] = state[1:4]
        r = self.renderer
        r.update_scene(d, camera=self.camera)
        scn = r.scene
        if scn.ngeom < scn.maxgeom:
            mujoco.mjv_initGeom(scn.geoms[scn.ngeom], mujoco.mjtGeom.mjGEOM_SPHERE, np.array([0.03, 0.0, 0.0]),
                                np.asarray(ref[:3], dtype=float), np.eye(3).reshape(-1),
                                np.array([0.9, 0.1, 0.1, 0.8], dtype=np.float32))
            scn.ngeom += 1
        return r.render()

    def close(self) -> None:
        self.renderer.close()
