"""The project's one switch for compiled kernels.

quad-mj's per-tick math (sliding surfaces, RBF networks, the attitude filter, the
cascade, the mixer, the plant read-out) is written once as plain Python on scalars
and float64 arrays and compiled with numba's ``njit``, cached on disk: the first run
on a machine compiles (10-30 s), later runs load the machine code. The closed loop
calls one fused kernel per physics step, which is what keeps it within a small factor
of the bare ``mj_step`` (``benchmarks/bench_closed_loop.py``).

``QUAD_MJ_NO_JIT=1`` runs the very same functions as plain Python (for debugging
and for checking that compiled and interpreted results agree).

Cache trap: numba invalidates a cached function only when *its own* file changes, not
when a kernel it calls (and inlined) in another module does, so a stale fused kernel
can silently run old code. quad-mj therefore keys its cache folder on a hash of every
source file of the package: ``$XDG_CACHE_HOME/quad-mj/numba-<hash>`` (the base folder
can be set with ``QUAD_MJ_CACHE_DIR``).

No side effects on other libraries: the folder is given to quad-mj's own functions
through a cache locator of their own; numba's process-wide settings
(``NUMBA_CACHE_DIR``, ``numba.config.CACHE_DIR``) are left as the user set them, so
other numba code in the same process caches where it always did.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

JIT = os.environ.get("QUAD_MJ_NO_JIT", "") in ("", "0")


def _source_roots() -> list[Path]:
    """The folders of quad-mj's Python sources (the controllers package is installed from its own folder)."""
    roots = [Path(__file__).resolve().parent]
    try:
        spec = importlib.util.find_spec("quad_mj.controllers")
        if spec and spec.submodule_search_locations:
            roots += [Path(p).resolve() for p in spec.submodule_search_locations]
    except (ImportError, ValueError):
        pass
    return roots


def cache_dir() -> str:
    """quad-mj's numba cache folder: ``<base>/numba-<hash of every quad-mj source file>``."""
    h = hashlib.sha256()
    for root in _source_roots():
        for f in sorted(root.glob("*.py")):
            h.update(f.name.encode())
            h.update(f.read_bytes())
    default = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "quad-mj"
    base = Path(os.environ.get("QUAD_MJ_CACHE_DIR", default))
    return str(base / f"numba-{h.hexdigest()[:16]}")


if JIT:
    import numba
    from numba.core import caching

    _CACHE_DIR = cache_dir()
    # numba's locator of a user-given folder (public from numba 0.60 on, underscored before)
    _UserDir: Any = getattr(caching, "UserProvidedCacheLocator", None) or caching._UserProvidedCacheLocator

    class _Locator(_UserDir):
        """numba's user-directory locator, pointed at quad-mj's folder instead of ``numba.config.CACHE_DIR``."""

        def __init__(self, py_func: Any, py_file: str) -> None:
            super().__init__(py_func, py_file)
            self._cache_path = os.path.join(_CACHE_DIR, self.get_suitable_cache_subpath(py_file))

        @classmethod
        def from_function(cls, py_func: Any, py_file: str) -> Any:
            # skip UserProvidedCacheLocator's own check of numba.config.CACHE_DIR: ours is always set
            return super(_UserDir, cls).from_function(py_func, py_file)

    class _Impl(caching.CompileResultCacheImpl):
        _locator_classes = [_Locator, *caching.CompileResultCacheImpl._locator_classes]

    class _Cache(caching.FunctionCache):
        _impl_class = _Impl

    def njit(fn: F | None = None, *, inline: bool = False) -> Any:
        """Compile ``fn`` in nopython mode (GIL released), cached in quad-mj's own folder.

        ``@njit(inline=True)``: numba inlines the function into its compiled callers
        (``inline='always'``): no call, no array arguments passed and reference-counted per call."""
        if fn is None:
            return lambda f: njit(f, inline=inline)
        d = numba.njit(nogil=True, inline="always" if inline else "never")(fn)
        d._cache = _Cache(d.py_func)  # what cache=True does (Dispatcher.enable_caching), with our locator
        return d  # type: ignore[return-value]

else:

    def njit(fn: F | None = None, *, inline: bool = False) -> Any:
        return fn if fn is not None else (lambda f: f)


__all__ = ["njit", "JIT", "cache_dir"]
