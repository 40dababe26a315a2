"""numba's side of the native callback (:mod:`quad_mj.sim.native`): its intrinsics, its source and
its cache, made when a callback is built through numba (a compile, or a load from numba's cache
where the callback's object code was not kept, :mod:`quad_mj.sim.objcode`). Imported only then: a
warm run loads the callback's machine code without numba."""

from __future__ import annotations

import contextlib
import hashlib
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace
from typing import Any

from quad_mj import jit
from quad_mj.sim import objcode
from quad_mj.sim.registry import (  # noqa: F401  (globals of the compiled callback's source)
    _TABLE,
    H_AFRC,
    H_CTRL,
    H_DT,
    H_DWORDS,
    H_HIGH,
    H_LASTMISS,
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
    OK,
    SLOT,
    STEP_RAISED,
    SYMBOL,
    WRONG_CALLBACK,
    WRONG_MODEL,
)

__all__ = ["numba_parts"]

_PARTS: Any = None


def numba_parts() -> Any:
    """numba's side of the callback (its intrinsics, the callback's source, its cache), made once,
    when a callback is built through numba (a compile, or a load without a sidecar)."""
    global _PARTS
    if _PARTS is not None:
        return _PARTS
    jit.numba_ready()
    import llvmlite.binding as _llvm
    from llvmlite import ir as _ir
    from numba import carray, types
    from numba.core import cgutils
    from numba.core.ccallback import CFunc
    from numba.core.errors import NumbaError
    from numba.extending import intrinsic

    _llvm.add_symbol(SYMBOL, _TABLE.ctypes.data)  # resolved when a callback's machine code is linked

    @intrinsic
    def _table_address(typingctx: Any) -> Any:
        """The registry's address: the linker symbol SYMBOL (no constant in the machine code)."""
        def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
            mod = builder.module
            gv = mod.globals.get(SYMBOL)
            if gv is None:
                gv = _ir.GlobalVariable(mod, _ir.IntType(64), name=SYMBOL)
                gv.linkage = "external"
            return builder.ptrtoint(gv, _ir.IntType(64))
        return types.int64(), codegen

    @intrinsic
    def _address(typingctx: Any, p: Any) -> Any:
        """A void pointer as an int64."""
        def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
            return builder.ptrtoint(args[0], _ir.IntType(64))
        return types.int64(types.voidptr), codegen

    def _pointer_intrinsic(dtype: Any) -> Any:
        @intrinsic
        def ptr(typingctx: Any, a: Any) -> Any:
            def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
                return builder.inttoptr(args[0], context.get_value_type(sig.return_type))
            return types.CPointer(dtype)(types.int64), codegen
        return ptr

    _f64p = _pointer_intrinsic(types.float64)
    _i64p = _pointer_intrinsic(types.int64)

    @intrinsic
    def _fence(typingctx: Any) -> Any:
        """A sequentially consistent memory fence."""
        def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
            builder.fence("seq_cst")
            return cgutils.get_null_value(_ir.IntType(64))
        return types.int64(), codegen

    _TABLE_LEN = _TABLE.shape[0]

    def _callback_source(step: Any, owner: int) -> Callable[[Any, Any], None]:
        """The Python source of the callback for ``step``; ``owner`` tags its slots."""

        def native_control(m: Any, d: Any) -> None:
            tab = carray(_i64p(_table_address()), (_TABLE_LEN,))
            da = _address(d)
            s = -1
            for i in range(tab[H_HIGH]):
                if tab[HEADER + i * SLOT + K_KEY] == da:
                    s = HEADER + i * SLOT
                    break
            if s < 0:
                tab[H_MISSES] += 1
                tab[H_LASTMISS] = da
                return
            tab[s + K_BUSY] = 1
            _fence()
            if tab[s + K_KEY] != da:  # unregistered meanwhile
                tab[s + K_BUSY] = 0
                tab[H_MISSES] += 1
                tab[H_LASTMISS] = da
                return
            tab[s + K_CALLS] += 1
            if tab[s + K_CODE] == OK:
                if tab[s + K_OWNER] != owner:
                    tab[s + K_CODE] = WRONG_CALLBACK
                elif tab[s + K_MODEL] != _address(m):
                    tab[s + K_CODE] = WRONG_MODEL
                else:
                    dw = carray(_i64p(da), (tab[H_DWORDS],))
                    mw = carray(_f64p(_address(m)), (tab[H_MWORDS],))
                    nbody = tab[s + K_NBODY]
                    qpos = carray(_f64p(dw[tab[H_QPOS]]), (tab[s + K_NQ],))
                    qvel = carray(_f64p(dw[tab[H_QVEL]]), (tab[s + K_NV],))
                    xmat = carray(_f64p(dw[tab[H_XMAT]]), (nbody * 9,))
                    xfrc = carray(_f64p(dw[tab[H_XFRC]]), (nbody * 6,))
                    ctrl = carray(_f64p(dw[tab[H_CTRL]]), (tab[s + K_NU],))
                    afrc = carray(_f64p(dw[tab[H_AFRC]]), (tab[s + K_NU],))
                    lanes = carray(_i64p(tab[s + K_LANES]), (tab[s + K_G], tab[s + K_NL]))
                    W = carray(_f64p(tab[s + K_W]), (tab[s + K_NW],))
                    X = carray(_f64p(tab[s + K_X]), (tab[s + K_NX],))
                    clock = carray(_i64p(tab[s + K_CLOCK]), (tab[s + K_NCLOCK],))
                    try:
                        step(qpos, qvel, xmat, xfrc, ctrl, afrc, lanes, W, X, clock, mw[tab[H_DT]])
                    except Exception:  # noqa: BLE001  (numba: recorded, never propagated)
                        tab[s + K_CODE] = STEP_RAISED
            _fence()
            tab[s + K_BUSY] = 0

        return native_control

    class _CallbackCache(jit.cache_class()):
        """quad-mj's cache folder, keyed on the step function's identity instead of numba's
        pickle of the closure (a dispatcher pickles with a per-process id, which would
        never hit across processes)."""

        def __init__(self, py_func: Any, key: str) -> None:
            self._step_key = key
            super().__init__(py_func)

        def _index_key(self, sig: Any, codegen: Any) -> Any:
            code = hashlib.sha256(self._py_func.__code__.co_code).hexdigest()
            return (sig, codegen.magic_tuple(), (code, self._step_key))

        def _keep(self, libdata: Any, fndesc: Any) -> None:
            """Write the callback's object code for loads without numba (:mod:`quad_mj.sim.objcode`);
            where numba's data is not what is expected, nothing (later runs load through numba)."""
            with contextlib.suppress(Exception):
                _name, kind, (obj, _bitcode) = libdata
                if kind == "object" and isinstance(obj, bytes):
                    objcode.save(Path(jit.active_dir(), "steps"), self._step_key, obj, fndesc.llvm_cfunc_wrapper_name)

        def save_overload(self, sig: Any, data: Any) -> None:
            """numba's, and the callback's object code kept beside it."""
            super().save_overload(sig, data)
            with contextlib.suppress(Exception):
                self._keep(data.library.serialize_using_object_code(), data.fndesc)

        def _load_overload(self, sig: Any, target_context: Any) -> Any:
            """numba's; a load from a folder without the callback's object code (a sidecar lost,
            or never written) writes it from the loaded payload (numba's CompileResult reduced:
            the library's serialized state first, the function descriptor second)."""
            if not self._enabled:
                return None
            data = self._cache_file.load(self._index_key(sig, target_context.codegen()))
            if data is None:
                return None
            if not objcode.exists(Path(jit.active_dir(), "steps"), self._step_key):
                with contextlib.suppress(Exception):
                    self._keep(data[0], data[1])
            return self._impl.rebuild(target_context, data)



    _PARTS = SimpleNamespace(CFunc=CFunc, types=types, NumbaError=NumbaError, callback_source=_callback_source,
                             CallbackCache=_CallbackCache)
    return _PARTS
