"""Load the built ``cffirmware`` bindings, a fresh copy of the C library per run.

The firmware keeps controller state in C file statics (``controllerPid``'s PID objects, its
attitude setpoint and last setpoint mode, ``controllerBrescianini``'s filters), and its
``...Init()`` functions do not return all of them to their boot values (measured: a
``controllerPid`` run after ``controllerPidInit()`` differs from the same run on a freshly loaded
library). Two quad-mj controllers sharing one loaded library would also share that state.
:func:`fresh` therefore hands out a module as the firmware is at boot: the extension
``_cffirmware*.so`` copied to a file of its own (the dynamic loader shares a library by path and
inode, so a copy is a separate image with separate statics) and the SWIG wrapper
``cffirmware.py`` executed against it. Each copy maps about 3 MB of (file-backed) code; the
files are reused across processes (``copies/<n>-...`` in the build's cache folder).
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import shutil
import sys
import threading
import types
from pathlib import Path

from quad_mj.firmware.build import FirmwareError, build_bindings

__all__ = ["fresh", "bindings_dir"]

_LOCK = threading.Lock()
_COUNT: dict[str, int] = {}
_DIR: Path | None = None


def bindings_dir() -> Path:
    """The ``build/`` folder of the bindings (built on first use: ``quad-mj firmware build`` ahead avoids the wait).

    Raises:
      FirmwareError: no firmware tree, a missing build tool or a failed build.
    """
    global _DIR
    if _DIR is None:
        _DIR = build_bindings().path
    return _DIR


def _load_copy(build: Path, n: int) -> types.ModuleType:
    """Copy ``n`` of the bindings in ``build``: the extension under a file of its own, the wrapper run against it."""
    (so,) = sorted(build.glob("_cffirmware*.so"))[:1] or [None]
    if so is None:
        raise FirmwareError(f"firmware: {build} holds no _cffirmware*.so (rebuild with 'quad-mj firmware build')")
    copies = build.parent.parent / "copies"
    copies.mkdir(exist_ok=True)
    dst = copies / f"{n}-{so.name}"
    if not dst.is_file() or dst.stat().st_size != so.stat().st_size:
        tmp = dst.with_suffix(f".tmp{threading.get_ident()}")
        shutil.copyfile(so, tmp)  # a copy, not a link: a link shares the inode, so the loader would share the image
        tmp.replace(dst)
    loader = importlib.machinery.ExtensionFileLoader("_cffirmware", str(dst))
    spec = importlib.util.spec_from_file_location("_cffirmware", dst, loader=loader)
    assert spec is not None
    ext = importlib.util.module_from_spec(spec)
    loader.exec_module(ext)
    wspec = importlib.util.spec_from_file_location(f"quad_mj_cffirmware_{n}", build / "cffirmware.py")
    assert wspec is not None and wspec.loader is not None
    mod = importlib.util.module_from_spec(wspec)
    saved = sys.modules.get("_cffirmware")
    sys.modules["_cffirmware"] = ext  # the wrapper's `import _cffirmware` finds this copy
    try:
        wspec.loader.exec_module(mod)
    finally:
        if saved is None:
            sys.modules.pop("_cffirmware", None)
        else:
            sys.modules["_cffirmware"] = saved
    return mod


def fresh(build: Path | None = None) -> types.ModuleType:
    """A ``cffirmware`` module of its own, its C statics at their boot values."""
    b = build or bindings_dir()
    key = str(b)
    with _LOCK:
        n = _COUNT.get(key, 0)
        _COUNT[key] = n + 1
    return _load_copy(b, n)
