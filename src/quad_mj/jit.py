"""The project's one switch for compiled kernels.

quad-mj's per-tick math (sliding surfaces, RBF networks, the attitude filter, the
cascade, the mixer, the plant read-out) is written once as plain Python on scalars
and float64 arrays and compiled with numba's ``njit`` (``cache=True``: compiled once
per machine, then loaded from ``__pycache__``). The closed loop calls one fused kernel
per physics step, which is what keeps it within a small factor of the bare
``mj_step`` (``benchmarks/bench_closed_loop.py``).

``QUAD_MJ_NO_JIT=1`` runs the very same functions as plain Python (for debugging
and for checking that compiled and interpreted results agree).

Cache trap: numba invalidates a cached function only when *its own* file changes, not
when a kernel it calls (and inlined) in another module does, so a stale fused kernel
can silently run old code. quad-mj therefore keys the cache folder on a hash of every
source file of the package (``$XDG_CACHE_HOME/quad-mj/numba-<hash>``; override with
``NUMBA_CACHE_DIR``).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

JIT = os.environ.get("QUAD_MJ_NO_JIT", "") in ("", "0")


def _cache_dir() -> str:
    import hashlib
    from pathlib import Path

    h = hashlib.sha256()
    pkg = Path(__file__).resolve().parent
    roots = [pkg]
    try:  # the controllers package is installed from its own folder (package-dir mapping)
        import importlib.util

        spec = importlib.util.find_spec("quad_mj.controllers")
        if spec and spec.submodule_search_locations:
            roots += [Path(p) for p in spec.submodule_search_locations]
    except (ImportError, ValueError):
        pass
    for root in roots:
        for f in sorted(root.glob("*.py")):
            h.update(f.name.encode())
            h.update(f.read_bytes())
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "quad-mj"
    return str(base / f"numba-{h.hexdigest()[:16]}")


if JIT:
    if "NUMBA_CACHE_DIR" not in os.environ:
        os.environ["NUMBA_CACHE_DIR"] = _cache_dir()
    import numba
    import numba.core.config

    numba.core.config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]

    def njit(fn: F) -> F:
        """Compile ``fn`` in nopython mode, cached on disk."""
        return numba.njit(cache=True, nogil=True)(fn)  # type: ignore[return-value]

else:

    def njit(fn: F) -> F:
        return fn


__all__ = ["njit", "JIT"]
