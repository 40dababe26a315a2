"""The project's one switch for compiled kernels.

quad-mj's per-tick math (sliding surfaces, RBF networks, the attitude filter, the
cascade, the mixer, the plant read-out) is written once as plain Python on scalars
and float64 arrays and compiled with numba's ``njit`` (``cache=True``: compiled once
per machine, then loaded from ``__pycache__``). The closed loop calls one fused kernel
per physics step, which is what keeps it within a small factor of the bare
``mj_step`` (``benchmarks/bench_closed_loop.py``).

``QUAD_MJ_NO_JIT=1`` runs the very same functions as plain Python (for debugging
and for checking that compiled and interpreted results agree).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

JIT = os.environ.get("QUAD_MJ_NO_JIT", "") in ("", "0")

if JIT:
    import numba

    def njit(fn: F) -> F:
        """Compile ``fn`` in nopython mode, cached on disk."""
        return numba.njit(cache=True, nogil=True)(fn)  # type: ignore[return-value]

else:

    def njit(fn: F) -> F:
        return fn


__all__ = ["njit", "JIT"]
