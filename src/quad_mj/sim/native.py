"""A compiled MuJoCo control callback around one compiled per-physics-step function.

MuJoCo calls its global ``mjcb_control`` with the raw ``(const mjModel*, mjData*)`` of
whatever ``mj_step`` is running. :class:`NativeCallback` turns a numba-jitted *step
function* with the fixed signature ::

    step(qpos, qvel, xmat, xfrc, ctrl, afrc, lanes, W, X, clock, dt) -> None

(qpos (nq,), qvel (nv,), xmat (nbody*9,) flat, xfrc (nbody*6,) flat = ``xfrc_applied``,
ctrl (nu,), afrc (nu,) = ``actuator_force``: the MjData buffers, float64; lanes int64
(G, NL) C-contiguous; W, X float64 1-D; clock int64 1-D; dt the timestep, s) into a numba
``cfunc`` that MuJoCo calls natively: no Python object is touched, the GIL stays
released (``mujoco.mj_step`` releases it), and threads stepping different ``MjData``
run in parallel.

How the callback finds its arrays. A process-wide *registry* (one int64 table, exported
to the compiled code as the linker symbol ``quad_mj_native_registry_v1``, so that the
compiled callback holds no process-specific address and is cached on disk like every
other kernel, see :mod:`quad_mj.jit`) has one slot per registered ``MjData``: its
address (the key), its model's address, the sizes nq, nv, nbody, nu, and the addresses
and shapes of lanes, W, X, clock. :meth:`NativeCallback.register` fills a slot; the
callback scans the slots for the ``mjData*`` it is given. The MjData buffers themselves
are read from the ``mjData`` struct on every call, at field offsets located at import
time for the installed MuJoCo by finding known buffer addresses (``d.qpos.ctypes.data``
...) inside the struct's memory (:func:`struct_offsets`); the timestep is read from
``mjModel.opt`` the same way.

Threads: each slot is touched only by the thread stepping its MjData. Registration
publishes a slot's key last (after a memory fence); unregistration clears the key, then
waits until the slot's busy flag (set by the callback around its work, fenced) is down,
so a slot's arrays are never released while the callback uses them. The registry keeps
the registered objects alive until :meth:`Registration.close`.

How it is built: numba compiles the callback (:mod:`quad_mj.sim.native_build`) and caches it; its
object code is also kept beside numba's cache, and a later process loads that with llvmlite alone,
without importing numba (:mod:`quad_mj.sim.objcode`: the same machine code; a warm run's start).

Errors never leave the callback: a step that raises (numba's exceptions, e.g. an
integer division by zero), a call for an MjData nobody registered, an MjData stepped
with another model than it was registered with, or one registered with another
callback: each is recorded (:meth:`Registration.code`, :func:`misses`) and the step is
not called for it again until :meth:`Registration.clear`; MuJoCo keeps stepping.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import inspect
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from quad_mj import jit
from quad_mj.errors import QuadMjError
from quad_mj.sim import objcode
from quad_mj.sim.registry import (  # the registry's layout and its table (re-exported: OK, CODE_NAMES, ...)
    _TABLE,
    CAPACITY,
    CODE_NAMES,
    H_AFRC,
    H_CTRL,
    H_DT,
    H_DWORDS,
    H_HIGH,
    H_LASTMISS,
    H_MAGIC,
    H_MISSES,
    H_MWORDS,
    H_QPOS,
    H_QVEL,
    H_XFRC,
    H_XMAT,
    HEADER,
    K_BUSY,
    K_CALLS,
    K_CLOCK,
    K_CODE,
    K_G,
    K_KEY,
    K_LANES,
    K_MODEL,
    K_NBODY,
    K_NCLOCK,
    K_NL,
    K_NQ,
    K_NU,
    K_NV,
    K_NW,
    K_NX,
    K_OWNER,
    K_W,
    K_X,
    MAGIC,
    OK,
    SLOT,
    STEP_RAISED,
    SYMBOL,
    WRONG_CALLBACK,
    WRONG_MODEL,
)

__all__ = ["NativeCallback", "Registration", "NativeError", "struct_offsets", "misses", "reset_misses",
           "OK", "STEP_RAISED", "WRONG_MODEL", "WRONG_CALLBACK", "CODE_NAMES", "CAPACITY"]


class NativeError(QuadMjError):
    """The native callback cannot be built or a registration is invalid."""



_FIELDS = ("qpos", "qvel", "xmat", "xfrc_applied", "ctrl", "actuator_force")
_HWORD = dict(zip(_FIELDS, (H_QPOS, H_QVEL, H_XMAT, H_XFRC, H_CTRL, H_AFRC)))


# --------------------------------------------------------------------------- struct offsets

def _allocation_size(address: int) -> int | None:
    """Usable bytes of the heap block at ``address`` (MuJoCo allocates its structs with
    malloc), or None where the C library cannot tell."""
    try:
        if sys.platform.startswith("linux"):
            f = ctypes.CDLL(None).malloc_usable_size
        elif sys.platform == "darwin":
            f = ctypes.CDLL(None).malloc_size
        else:
            return None
    except (OSError, AttributeError):
        return None
    f.restype, f.argtypes = ctypes.c_size_t, [ctypes.c_void_p]
    return int(f(address))


def _words(address: int, nbytes: int) -> np.ndarray:
    return np.frombuffer(ctypes.string_at(address, nbytes), dtype=np.int64).copy()


_PROBE_XML = """<mujoco><option timestep="{dt!r}"/><worldbody><body><freejoint/>
<geom size=".1" mass="1"/><site name="s"/></body></worldbody>
<actuator><general site="s" gear="0 0 1 0 0 0"/><general site="s" gear="0 0 0 0 0 1"/></actuator></mujoco>"""
_PROBE_DT = 0.000987654321012345  # a timestep no other mjOption field holds


def struct_offsets() -> dict[str, int]:
    """Byte offsets, in the installed MuJoCo's ``mjData`` struct, of the pointers qpos,
    qvel, xmat, xfrc_applied, ctrl, actuator_force, and of ``mjModel.opt.timestep``.

    Found on a private probe model: each pointer field is the *last* 8-byte word of the
    struct equal to the buffer's address (a field declared before it may alias the same
    address: the buffer's start, or an empty array), the timestep the one word equal to
    a timestep no other option has. Every registration checks them again on its own
    MjData and MjModel.

    Raises:
      NativeError: a field is not found (naming it and the MuJoCo version).
    """
    m = mujoco.MjModel.from_xml_string(_PROBE_XML.format(dt=_PROBE_DT))
    d = mujoco.MjData(m)
    if not (isinstance(getattr(m, "_address", None), int) and isinstance(getattr(d, "_address", None), int)):
        raise NativeError(f"native: MuJoCo {mujoco.__version__}'s Python bindings do not give the structs' "
                          "addresses (MjModel._address, MjData._address); the native callback is not available")
    out: dict[str, int] = {}
    for name, obj, bound in (("mjData", d, 1 << 20), ("mjModel", m, 1 << 16)):
        size = _allocation_size(obj._address)
        if size is None or size < 64:
            raise NativeError(f"native: cannot tell the size of MuJoCo {mujoco.__version__}'s {name} struct on "
                              f"{sys.platform} (malloc_usable_size); the native callback is not available")
        size = min(size, bound)
        words = _words(obj._address, size - size % 8)
        if name == "mjData":
            for field in _FIELDS:
                hit = np.nonzero(words == getattr(d, field).ctypes.data)[0]
                if hit.size == 0:
                    raise NativeError(f"native: mjData.{field} not found in MuJoCo {mujoco.__version__}'s mjData "
                                      "struct; the native callback is not available")
                out[field] = int(hit[-1]) * 8
        else:
            hit = np.nonzero(words.view(np.float64) == _PROBE_DT)[0]
            if hit.size != 1:
                raise NativeError(f"native: mjModel.opt.timestep not found once ({hit.size} hits) in MuJoCo "
                                  f"{mujoco.__version__}'s mjModel struct; the native callback is not available")
            out["timestep"] = int(hit[0]) * 8
    return out


# --------------------------------------------------------------------------- the registry

_LOCK = threading.Lock()
_LIVE: dict[int, Registration] = {}  # slot -> its registration (keeps every registered object alive)
_OFFSETS: dict[str, int] | None = None

def _step_key(step: Any) -> str:
    """A stable identity of a jitted step function: module, name, bytecode, constants and
    the text of its source file (quad-mj's own files are in the cache folder's name)."""
    f = getattr(step, "py_func", None)
    if f is None or not (isinstance(step, jit.Deferred) or hasattr(step, "overloads")):
        raise NativeError(f"native: the step function {step!r} is not a numba-jitted function "
                          "(quad_mj.jit.njit or numba.njit)")
    h = hashlib.sha256()
    h.update(f"{f.__module__}.{f.__qualname__}".encode())
    h.update(f.__code__.co_code)
    h.update(repr(f.__code__.co_consts).encode())
    try:
        src = inspect.getsourcefile(f)
        if src:
            h.update(Path(src).read_bytes())
    except (OSError, TypeError):
        pass
    return h.hexdigest()


_VERIFIED: dict[str, int] | None = None
"""The offsets (:func:`_offsets`) a registration found to hold, for an MjData and its MjModel: a fact of
the structs' layout, so the next registrations do not read them again (other offsets are checked)."""


def _offsets() -> dict[str, int]:
    global _OFFSETS
    if _OFFSETS is None:
        off = struct_offsets()
        with _LOCK:
            _TABLE[H_MAGIC] = MAGIC
            for f in _FIELDS:
                _TABLE[_HWORD[f]] = off[f] // 8
            _TABLE[H_DT] = off["timestep"] // 8
            _TABLE[H_DWORDS] = max(off[f] for f in _FIELDS) // 8 + 1
            _TABLE[H_MWORDS] = off["timestep"] // 8 + 1
        _OFFSETS = off
    return _OFFSETS


def misses() -> tuple[int, int]:
    """(calls of any native callback for an MjData that was not registered, the last such
    mjData address); the count is approximate when several threads miss at once."""
    return int(_TABLE[H_MISSES]), int(_TABLE[H_LASTMISS])


def reset_misses() -> None:
    """Zero the miss count."""
    _TABLE[H_MISSES] = 0
    _TABLE[H_LASTMISS] = 0


def _check_array(name: str, a: Any, dtype: type, ndim: int) -> np.ndarray:
    if not isinstance(a, np.ndarray):
        raise NativeError(f"native: {name} must be a numpy array, not {type(a).__name__}")
    if a.dtype != dtype or a.ndim != ndim or not a.flags.c_contiguous or not a.flags.writeable:
        raise NativeError(f"native: {name} must be a writeable C-contiguous {ndim}-D {np.dtype(dtype).name} array, "
                          f"got {a.ndim}-D {a.dtype} (c_contiguous={a.flags.c_contiguous}, "
                          f"writeable={a.flags.writeable})")
    return a


@dataclass(eq=False)
class Registration:
    """One MjData's slot in the registry (made by :meth:`NativeCallback.register`).

    Holds the model, data and arrays until :meth:`close`. Use it as a context manager.
    """

    slot: int
    model: mujoco.MjModel
    data: mujoco.MjData
    lanes: np.ndarray
    W: np.ndarray
    X: np.ndarray
    clock: np.ndarray

    @property
    def _base(self) -> int:
        return HEADER + self.slot * SLOT

    @property
    def open(self) -> bool:
        """Whether the slot is still registered."""
        return _LIVE.get(self.slot) is self

    def code(self) -> int:
        """The slot's code: OK, STEP_RAISED, WRONG_MODEL or WRONG_CALLBACK (see CODE_NAMES)."""
        return int(_TABLE[self._base + K_CODE])

    def calls(self) -> int:
        """Callback calls for this MjData since registration (RK4: 4 per mj_step)."""
        return int(_TABLE[self._base + K_CALLS])

    def clear(self) -> None:
        """Zero the code and the call count (between steps of this MjData)."""
        _TABLE[self._base + K_CODE] = OK
        _TABLE[self._base + K_CALLS] = 0

    def check(self) -> None:
        """Raise NativeError if the slot recorded a code."""
        c = self.code()
        if c != OK:
            raise NativeError(f"native: slot {self.slot}: {CODE_NAMES.get(c, f'code {c}')}")

    def update(self, *, lanes: np.ndarray | None = None, W: np.ndarray | None = None, X: np.ndarray | None = None,
               clock: np.ndarray | None = None) -> None:
        """Point the slot at new arrays (e.g. a chunk's X), between steps of this MjData."""
        if not self.open:
            raise NativeError(f"native: slot {self.slot} is closed")
        b = self._base
        if lanes is not None:
            self.lanes = _check_array("lanes", lanes, np.int64, 2)
            _TABLE[b + K_LANES], _TABLE[b + K_G], _TABLE[b + K_NL] = lanes.ctypes.data, *lanes.shape
        for name, a, kp, kn, dt in (("W", W, K_W, K_NW, np.float64), ("X", X, K_X, K_NX, np.float64),
                                    ("clock", clock, K_CLOCK, K_NCLOCK, np.int64)):
            if a is not None:
                setattr(self, name, _check_array(name, a, dt, 1))
                _TABLE[b + kp], _TABLE[b + kn] = a.ctypes.data, a.shape[0]
        _fence_py()

    def close(self, timeout: float = 10.0) -> None:
        """Unregister: clear the key, wait until the callback is out of the slot, release
        the objects. Idempotent.

        Raises:
          NativeError: the callback stayed in the slot for ``timeout`` s.
        """
        with _LOCK:
            if _LIVE.get(self.slot) is not self:
                return
            b = self._base
            _publish(b + K_KEY, 0)
            t0 = time.monotonic()
            while _TABLE[b + K_BUSY] != 0:
                if time.monotonic() - t0 > timeout:
                    raise NativeError(f"native: slot {self.slot}: the callback did not leave it in {timeout} s")
                time.sleep(0)
            del _LIVE[self.slot]

    def __enter__(self) -> Registration:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _publish(i: int, value: int) -> None:
    """``_TABLE[i] = value`` between two fences (what the callback reads next sees the slot's other
    words written before): :func:`quad_mj.sim.objcode.publisher`, no numba."""
    objcode.publisher()(_TABLE.ctypes.data, i, value)


def _fence_py() -> None:
    if jit.JIT:
        _publish(H_MAGIC, MAGIC)


class NativeCallback:
    """The native control callback of one step function (see the module docstring).

    ``pointer`` is what ``mujoco.set_mjcb_control`` takes; :meth:`installed` installs it
    for a ``with`` block; :meth:`register` tells it an MjData's arrays.

    Raises:
      NativeError: numba is off (QUAD_MJ_NO_JIT=1), ``step`` is not jitted, or MuJoCo's
        structs could not be read (:func:`struct_offsets`).
    """

    def __init__(self, step: Any) -> None:
        if not jit.JIT:
            raise NativeError("native: the native callback needs numba (QUAD_MJ_NO_JIT=1 is set)")
        self.step = step
        _offsets()
        key = _step_key(step)
        self.owner = int(key[:15], 16)  # tags this callback's slots (a constant of its machine code)
        t0 = time.perf_counter()
        self.cfunc: Any = None
        loaded = objcode.load(Path(jit.active_dir(), "steps"), key, {SYMBOL: _TABLE.ctypes.data})
        if loaded is not None:  # its machine code as numba compiled it, loaded without numba
            address = loaded.address
        else:
            address = self._build(step, key)
        self.loaded_without_numba = loaded is not None
        self.build_seconds = time.perf_counter() - t0
        self.from_cache = loaded is not None or self.cfunc.cache_hits > 0
        self.pointer = ctypes.cast(address, ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p))

    def _build(self, step: Any, key: str) -> int:
        """Compile the callback with numba, or load it from numba's cache; its address."""
        from quad_mj.sim.native_build import numba_parts

        nb = numba_parts()
        pyfunc = nb.callback_source(step, self.owner)
        cf = nb.CFunc(pyfunc, ((nb.types.voidptr, nb.types.voidptr), nb.types.void), locals={},
                      options={"nopython": True, "nogil": True})
        cf._cache = nb.CallbackCache(pyfunc, key)
        try:
            cf.compile()
        except nb.NumbaError as e:
            first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            raise NativeError(f"native: the step function {getattr(step, '__name__', step)!r} does not compile for "
                              "step(qpos, qvel, xmat, xfrc, ctrl, afrc, lanes, W, X, clock, dt) with float64 1-D "
                              f"buffers, int64 2-D lanes, int64 1-D clock, float dt: {first}") from None
        self.cfunc = cf
        return int(cf.address)

    def installed(self) -> contextlib.AbstractContextManager[None]:
        """Install the callback as ``mjcb_control`` (and drop MuJoCo's warning text) for a ``with``
        block; restore the previous ones on exit (:func:`quad_mj.sim.callback.control_callback`)."""
        from quad_mj.sim.callback import control_callback

        return control_callback(self.pointer)

    def register(self, m: mujoco.MjModel, d: mujoco.MjData, lanes: np.ndarray, W: np.ndarray, X: np.ndarray,
                 clock: np.ndarray) -> Registration:
        """Give MjData ``d`` (of model ``m``) its arrays; call before stepping it.

        Raises:
          NativeError: an array of the wrong kind, ``d`` already registered, the registry
            full, or the struct offsets do not hold for this MjData / MjModel.
        """
        global _VERIFIED
        off = _offsets()
        _check_array("lanes", lanes, np.int64, 2)
        for name, a, dt in (("W", W, np.float64), ("X", X, np.float64), ("clock", clock, np.int64)):
            _check_array(name, a, dt, 1)
        if off is not _VERIFIED:  # (the structs' layout: the same for every MjData and MjModel of this MuJoCo)
            for f in _FIELDS:  # this MjData's pointers at the located offsets
                got = int(_words(d._address + off[f], 8)[0])
                if got != getattr(d, f).ctypes.data:
                    raise NativeError(f"native: mjData.{f} is not at byte {off[f]} of this MjData (MuJoCo "
                                      f"{mujoco.__version__}); the native callback cannot step it")
            dt = np.frombuffer(ctypes.string_at(m._address + off["timestep"], 8), dtype=np.float64)[0]
            if dt != m.opt.timestep:
                raise NativeError(f"native: mjModel.opt.timestep is not at byte {off['timestep']} of this MjModel")
            _VERIFIED = off
        if d.qpos.shape[0] != m.nq or d.ctrl.shape[0] != m.nu:
            raise NativeError("native: the MjData was not made for this MjModel (nq or nu differ)")
        with _LOCK:
            for r in _LIVE.values():
                if r.data is d or r.data._address == d._address:
                    raise NativeError(f"native: this MjData is already registered (slot {r.slot})")
            free = [i for i in range(CAPACITY) if i not in _LIVE]
            if not free:
                raise NativeError(f"native: the registry is full ({CAPACITY} MjData registered); close some")
            i = free[0]
            b = HEADER + i * SLOT
            _TABLE[b : b + SLOT] = 0
            _TABLE[b + K_MODEL] = m._address
            _TABLE[b + K_OWNER] = self.owner
            _TABLE[b + K_NQ], _TABLE[b + K_NV], _TABLE[b + K_NBODY], _TABLE[b + K_NU] = m.nq, m.nv, m.nbody, m.nu
            reg = Registration(i, m, d, lanes, W, X, clock)
            _LIVE[i] = reg
            reg.update(lanes=lanes, W=W, X=X, clock=clock)
            if _TABLE[H_HIGH] < i + 1:
                _publish(H_HIGH, i + 1)
            _publish(b + K_KEY, d._address)
        return reg

    def python_callback(self, reg: Registration) -> Callable[[mujoco.MjModel, mujoco.MjData], None]:
        """The same work as a Python control callback for one registration (the reference
        path): ``step(d.qpos, ..., m.opt.timestep)`` on the registered arrays."""
        step = self.step
        lanes, W, X, clock = reg.lanes, reg.W, reg.X, reg.clock

        def callback(m: mujoco.MjModel, d: mujoco.MjData) -> None:
            step(d.qpos, d.qvel, d.xmat.reshape(-1), d.xfrc_applied.reshape(-1), d.ctrl, d.actuator_force, lanes,
                 W, X, clock, m.opt.timestep)

        return callback


_NATIVE: dict[int, Any] = {}
_NATIVE_LOCK = threading.Lock()


def native_callback(step: Any) -> Any:
    """The native callback (:class:`quad_mj.sim.native.NativeCallback`) of a compiled step, built once
    per process (loaded from numba's cache after the first); None where it cannot be built (numba
    off, a MuJoCo whose structs it cannot read): the runner then calls the step from Python."""
    key = id(step)
    with _NATIVE_LOCK:  # threads starting at once build it once
        if key not in _NATIVE:
            try:
                _NATIVE[key] = NativeCallback(step)
            except (NativeError, ImportError, OSError):
                _NATIVE[key] = None
        return _NATIVE[key]
