"""RGB frames of an env's vehicle with ``mujoco.Renderer`` (needs an OpenGL backend).

MuJoCo picks the backend from ``MUJOCO_GL`` when it is first imported: ``egl`` (a GPU or
Mesa's EGL) or ``osmesa`` (software) render without a display; the default (``glfw``)
needs one. On Linux without a display ``import quad_mj`` sets ``MUJOCO_GL`` to the first
of ``egl``, ``osmesa`` that works here (``quad_mj._gl``), and the first renderer says so in
one warning line. A backend that fails is not tried a second time (GLFW aborts the process
on its second failed initialisation): each later renderer raises the same one-line error.

The frame is drawn from a private ``MjData`` (the simulation's is never touched)
with a camera that follows the vehicle, and the reference point as a small red sphere.
"""

from __future__ import annotations

import os
import warnings

import mujoco
import numpy as np

from quad_mj import _gl
from quad_mj.errors import QuadMjWarning
from quad_mj.vehicle.airframe import Airframe

__all__ = ["Frames"]

_FAILED: str | None = None  # the error of the first renderer that could not get a context
_SAID = False  # the backend quad-mj chose was named once


def _backend() -> str:
    """The GL context MuJoCo loaded when it was imported: ``glfw``, ``egl``, ``osmesa``, ... (module name)."""
    ctx = getattr(mujoco, "GLContext", None)
    return getattr(ctx, "__module__", "none").rsplit(".", 1)[-1]


def _renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    """A ``mujoco.Renderer``, or one line saying why there is none (raised again, untried, after a failure)."""
    global _FAILED, _SAID
    if _FAILED is not None:
        raise RuntimeError(_FAILED)
    gl = os.environ.get("MUJOCO_GL", "<unset: glfw>")
    how = "set MUJOCO_GL=egl or osmesa (with libEGL or libOSMesa installed) before importing mujoco or quad_mj"
    if _backend() == "glfw" and _gl.headless():
        _FAILED = (f"render: no display (DISPLAY unset) and MuJoCo was imported with MUJOCO_GL={gl}, which needs "
                   f"one; {how}")
        raise RuntimeError(_FAILED)
    try:
        r = mujoco.Renderer(model, height, width)
    except Exception as e:
        _FAILED = (f"render: no OpenGL context with MUJOCO_GL={gl} ({type(e).__name__}: {' '.join(str(e).split())}); "
                   f"{how}")
        raise RuntimeError(_FAILED) from None
    if _gl.CHOSEN is not None and not _SAID:
        _SAID = True
        warnings.warn(f"render: no display, so rendering headless with MUJOCO_GL={_gl.CHOSEN} "
                      "(set MUJOCO_GL to choose another backend)", QuadMjWarning, stacklevel=3)
    return r


class Frames:
    """A renderer for one airframe's model: :meth:`frame` returns (height, width, 3) uint8."""

    def __init__(self, model: mujoco.MjModel, airframe: Airframe, height: int, width: int) -> None:
        self.renderer = _renderer(model, height, width)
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
