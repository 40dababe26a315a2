"""Pick MuJoCo's OpenGL backend on a machine without a display, before MuJoCo is imported.

MuJoCo reads ``MUJOCO_GL`` once, when ``import mujoco`` first runs (``mujoco/__init__``
imports its renderer, which imports the GL context). Its default on Linux, GLFW, needs an X
or Wayland display: without one, the first ``mujoco.Renderer`` fails and a second attempt
aborts the process (SIGABRT in GLFW's initialisation). ``quad_mj/__init__`` therefore calls
:func:`choose_headless_gl` first: on Linux with no ``DISPLAY``, no ``WAYLAND_DISPLAY`` and no
``MUJOCO_GL``, and with MuJoCo not imported yet, it sets ``MUJOCO_GL`` to the first headless
backend whose library loads and has what MuJoCo calls: EGL (with at least one EGL device),
then OSMesa. A ``MUJOCO_GL`` the user set is never changed.
"""

from __future__ import annotations

import ctypes
import os
import sys
from collections.abc import MutableMapping

__all__ = ["CHOSEN", "choose_headless_gl", "headless"]

CHOSEN: str | None = None
"""The backend :func:`choose_headless_gl` set (``egl`` or ``osmesa``), None if it set none."""


def headless(environ: MutableMapping[str, str] | None = None) -> bool:
    """True on Linux with neither an X (``DISPLAY``) nor a Wayland (``WAYLAND_DISPLAY``) display."""
    env = os.environ if environ is None else environ
    return sys.platform.startswith("linux") and not env.get("DISPLAY") and not env.get("WAYLAND_DISPLAY")


def _egl_works() -> bool:
    """libEGL loads and reports at least one device (what MuJoCo's EGL context opens)."""
    try:
        egl = ctypes.CDLL("libEGL.so.1")
        gpa = egl.eglGetProcAddress
        gpa.restype, gpa.argtypes = ctypes.c_void_p, [ctypes.c_char_p]
        addr = gpa(b"eglQueryDevicesEXT")
        if not addr:
            return False
        query = ctypes.CFUNCTYPE(ctypes.c_uint, ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(ctypes.c_int))(addr)
        n = ctypes.c_int(0)
        return bool(query(0, None, ctypes.byref(n))) and n.value > 0
    except (OSError, AttributeError):
        return False


def _osmesa_works() -> bool:
    """libOSMesa loads and has ``OSMesaCreateContextExt`` (what MuJoCo's OSMesa context calls)."""
    for name in ("libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so"):
        try:
            lib = ctypes.CDLL(name)
        except OSError:
            continue
        return hasattr(lib, "OSMesaCreateContextExt")
    return False


def choose_headless_gl(environ: MutableMapping[str, str] | None = None) -> str | None:
    """Set ``MUJOCO_GL`` to ``egl`` or ``osmesa`` on a headless Linux machine (see the module); return it.

    Returns None (and sets nothing) with a display, with ``MUJOCO_GL`` already set, once
    MuJoCo is imported (too late to matter), or when neither backend works here.
    """
    global CHOSEN
    env = os.environ if environ is None else environ
    if "MUJOCO_GL" in env or not headless(env) or "mujoco" in sys.modules:
        return None
    plat = env.get("PYOPENGL_PLATFORM", "").lower()  # MuJoCo's EGL/OSMesa contexts refuse another one
    for name, works in (("egl", _egl_works), ("osmesa", _osmesa_works)):
        if plat in ("", name) and works():
            env["MUJOCO_GL"] = name
            CHOSEN = name
            return name
    return None
