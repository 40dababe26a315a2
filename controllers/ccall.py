"""Calls into C by address from compiled kernels (the firmware controllers of ``crazyflie.py``).

:func:`call_ctrl5`, :func:`call_ctrl6`, :func:`call_pd`, :func:`call_cap` call a function at an
integer address, their other integer arguments its pointer arguments (byte addresses) and, for the
controllers, a uint32 tick: a numba intrinsic under the JIT (an indirect call, no Python), ``ctypes``
without it (``QUAD_MJ_NO_JIT=1``: the same C on the same bytes). Signatures: ``ctrl5(fn, control,
setpoint, sensors, state, tick)`` (controllerPid, controllerBrescianini), ``ctrl6(fn, self, ...)``
(controllerMellinger, controllerLee), ``pd(fn, control, uncapped)`` (powerDistribution),
``cap(fn, uncapped, pwm) -> 0/1`` (powerDistributionCap).

This module lives in the controllers package on purpose: its sources key quad-mj's numba cache
(:func:`quad_mj.jit.cache_dir`), and the kernels inline these calls.
"""

from __future__ import annotations

import ctypes
import functools
from typing import Any

from quad_mj.jit import JIT, deferred

__all__ = ["call_ctrl5", "call_ctrl6", "call_pd", "call_cap"]

_P = ctypes.c_void_p
_CTRL5 = ctypes.CFUNCTYPE(None, _P, _P, _P, _P, ctypes.c_uint32)
_CTRL6 = ctypes.CFUNCTYPE(None, _P, _P, _P, _P, _P, ctypes.c_uint32)
_PD = ctypes.CFUNCTYPE(None, _P, _P)
_CAP = ctypes.CFUNCTYPE(ctypes.c_bool, _P, _P)


def _py_ctrl5(fn: int, a: int, b: int, c: int, d: int, tick: int) -> None:
    _CTRL5(int(fn))(int(a), int(b), int(c), int(d), int(tick))


def _py_ctrl6(fn: int, a: int, b: int, c: int, d: int, e: int, tick: int) -> None:
    _CTRL6(int(fn))(int(a), int(b), int(c), int(d), int(e), int(tick))


def _py_pd(fn: int, a: int, b: int) -> None:
    _PD(int(fn))(int(a), int(b))


def _py_cap(fn: int, a: int, b: int) -> int:
    return int(_CAP(int(fn))(int(a), int(b)))


def _intrinsics() -> tuple[Any, Any, Any, Any]:
    from llvmlite import ir
    from numba import types
    from numba.extending import intrinsic

    i8p = ir.IntType(8).as_pointer()

    def lower(nptr: int, tick: bool, ret: bool) -> Any:
        """The call of a C function at address llargs[0] with nptr pointer arguments (and a uint32 tick)."""

        def codegen(context: Any, builder: Any, signature: Any, llargs: Any) -> Any:
            argt = [i8p] * nptr + ([ir.IntType(32)] if tick else [])
            rt = ir.IntType(8) if ret else ir.VoidType()
            fptr = builder.inttoptr(llargs[0], ir.FunctionType(rt, argt).as_pointer())
            vals = [builder.inttoptr(x, i8p) for x in llargs[1 : 1 + nptr]]
            if tick:
                vals.append(builder.trunc(llargs[1 + nptr], ir.IntType(32)))
            r = builder.call(fptr, vals)
            if ret:
                return builder.zext(builder.and_(r, ir.Constant(ir.IntType(8), 1)), ir.IntType(64))
            return context.get_dummy_value()

        return codegen

    @intrinsic
    def ctrl5(typingctx: Any, fn: Any, a: Any, b: Any, c: Any, d: Any, t: Any) -> Any:
        return types.void(fn, a, b, c, d, t), lower(4, True, False)

    @intrinsic
    def ctrl6(typingctx: Any, fn: Any, a: Any, b: Any, c: Any, d: Any, e: Any, t: Any) -> Any:
        return types.void(fn, a, b, c, d, e, t), lower(5, True, False)

    @intrinsic
    def pd(typingctx: Any, fn: Any, a: Any, b: Any) -> Any:
        return types.void(fn, a, b), lower(2, False, False)

    @intrinsic
    def cap(typingctx: Any, fn: Any, a: Any, b: Any) -> Any:
        return types.int64(fn, a, b), lower(2, False, True)

    return ctrl5, ctrl6, pd, cap


if JIT:  # made when numba is first needed (quad_mj.jit.Deferred): a warm run loads machine code without it
    _made = functools.cache(_intrinsics)
    call_ctrl5, call_ctrl6, call_pd, call_cap = (deferred(lambda i=i: _made()[i]) for i in range(4))
else:
    call_ctrl5, call_ctrl6, call_pd, call_cap = _py_ctrl5, _py_ctrl6, _py_pd, _py_cap
