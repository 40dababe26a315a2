"""The project's one switch for compiled kernels.

quad-mj's per-tick math (sliding surfaces, RBF networks, the attitude filter, the
cascade, the mixer, the plant read-out) is written once as plain Python on scalars
and float64 arrays and compiled with numba's ``njit``, cached on disk: the first run
on a machine compiles (10-30 s), later runs load the machine code. The closed loop
calls one fused kernel per physics step, which is what keeps it within a small factor
of the bare ``mj_step`` (``benchmarks/bench_closed_loop.py``).

``QUAD_MJ_NO_JIT=1`` runs the very same functions as plain Python (for debugging
and for checking that compiled and interpreted results agree).

numba is imported when it is first needed, not with quad-mj: :func:`njit` returns a
:class:`Deferred` that makes the dispatcher on first use, so a warm run, which loads its
closed loop's machine code without numba (:mod:`quad_mj.sim.objcode`), never imports it.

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

import contextlib
import hashlib
import importlib.util
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from quad_mj._atomic import write_bytes

F = TypeVar("F", bound=Callable[..., Any])

JIT = os.environ.get("QUAD_MJ_NO_JIT", "") in ("", "0")


def _roots() -> list[tuple[Path, tuple[str, ...]]]:
    """quad-mj's source folders, each with its place in the installed package, most specific first:
    the controllers package (its own folder ``controllers/`` in a checkout, ``quad_mj/controllers/`` in
    a wheel) and the package itself."""
    main = Path(__file__).resolve().parent
    roots: list[tuple[Path, tuple[str, ...]]] = []
    try:
        spec = importlib.util.find_spec("quad_mj.controllers")
        if spec and spec.submodule_search_locations:
            roots += [(Path(p).resolve(), (main.name, "controllers")) for p in spec.submodule_search_locations]
    except (ImportError, ValueError):
        pass
    return [*roots, (main, (main.name,))]


def _source_files() -> dict[str, Path]:
    """Every quad-mj source file that numba may compile, by its path in the installed package
    (``sim/step.py``, ``controllers/sliding.py``): the same keys from a checkout and from a wheel."""
    files: dict[str, Path] = {}
    for root, place in _roots():
        for top, dirs, names in os.walk(root):  # (os.walk, not Path.rglob: 1 ms, not 6, of every process's start)
            sub = os.path.relpath(top, root).replace(os.sep, "/")
            prefix = "/".join((*place[1:], *([] if sub == "." else [sub])))
            dirs[:] = [d for d in dirs if d != "__pycache__" and (prefix or d not in _NEVER_COMPILED)]
            for name in names:
                if not name.endswith(".py"):
                    continue
                rel = f"{prefix}/{name}" if prefix else name
                if rel in _NEVER_COMPILED:  # (a folder of it is pruned above)
                    continue
                files.setdefault(rel, Path(top, name))
    return dict(sorted(files.items()))


_NEVER_COMPILED = frozenset({"_atomic.py", "notices.py", "warmup.py", "serving.py", "api.py", "outcomes.py",
                             "testing.py", "pytest_plugin.py", "sim/objcode.py", "analysis", "studies", "checks",
                             "apps", "models", "configs"})
"""quad-mj modules and subpackages numba never compiles (no kernel, and no kernel imports them):
left out of the cache key, so that their wording, the metrics, the sweeps' bookkeeping, the Python
API and the apps change no machine code (``apps``, ``models`` and ``configs`` are also folders of their own in a
checkout, not under ``src/quad_mj``). Keep any ``njit`` out of them (a test checks)."""


def _numba_version() -> str:
    """numba's installed version (its distribution's ``Version:``), "none" without numba. Read from the
    ``numba-*.dist-info`` folder beside the package when there is exactly one (``importlib.metadata``,
    the fallback, costs 40-80 ms of every process's start: its import and a scan of ``sys.path``)."""
    try:
        spec = importlib.util.find_spec("numba")
        if spec is not None and spec.submodule_search_locations:
            site = Path(next(iter(spec.submodule_search_locations))).parent
            found = list(site.glob("numba-*.dist-info"))
            if len(found) == 1:
                with open(found[0] / "METADATA", encoding="utf-8") as f:
                    for line in f:
                        if line.startswith("Version:"):
                            return line.split(":", 1)[1].strip()
                        if not line.strip():  # (the headers end at the first blank line)
                            break
    except (OSError, ValueError, ImportError):
        pass
    try:
        from importlib.metadata import version

        return version("numba")
    except Exception:  # noqa: BLE001  (numba absent or unreadable metadata: QUAD_MJ_NO_JIT runs)
        return "none"


def hash_sources(h: Any) -> Any:
    """``h`` (a hashlib object) updated with every file of :func:`_source_files`, path and bytes, in order."""
    for rel, f in _source_files().items():
        h.update(rel.encode())
        h.update(f.read_bytes())
    return h


def cache_dir() -> str:
    """quad-mj's numba cache folder: ``<base>/numba-<hash>``, the hash of every quad-mj source file
    (by its path in the package, so a checkout and an installed wheel of the same code share it) and
    of numba's version (numba drops an index written by another version: two versions on one machine,
    as in CI's minimum-versions run, would otherwise recompile each other's kernels away)."""
    h = hash_sources(hashlib.sha256(f"numba {_numba_version()}\n".encode()))
    default = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "quad-mj"
    base = Path(os.environ.get("QUAD_MJ_CACHE_DIR", default))
    return str(base / f"numba-{h.hexdigest()[:16]}")


def active_dir() -> str:
    """The folder this process caches in: :func:`cache_dir` as it was when quad-mj was imported
    (numba's locators hold it from then on); :func:`cache_dir` now with numba off."""
    return _CACHE_DIR if JIT else cache_dir()


READ_ONLY_MISSES: list[str] = []
"""Functions compiled in this process that a read-only cache folder could not keep."""

FAST_INLINE = False
"""Whether numba's inliner copies each callee once (:func:`_one_copy_per_inline`): set by the
first compile of a quad-mj function in this process (False until then, and where numba's
source is not the expected one)."""
_INLINE_PATCHED = False

PREBUILT = Path(__file__).resolve().parent / "prebuilt"
"""Closed loops compiled ahead for a generic CPU (``scripts/prebuild.py``): the native callbacks of the
steps a first run most often needs (each built-in controller alone and all together, no effects), with
``MANIFEST.json`` naming the cache folder (:func:`cache_dir`'s name: these sources, this numba) they
belong to. :func:`_seed` copies them into that folder: a fresh machine's first ``quad-mj run`` or
``view`` of the paper then loads machine code instead of compiling for a minute."""


def _seed(folder: str) -> int:
    """Copy :data:`PREBUILT`'s files into ``folder``'s ``steps/`` where they are missing, when they
    belong to ``folder`` (its name, this Python, this OS and machine) and no ``NUMBA_*`` variable is set
    (each can change numba's code: that process compiles its own); the number copied. Each file is
    written whole (a temporary, renamed), the step's index entry last, so a process that finds the
    entry finds its machine code. ``QUAD_MJ_PREBUILT=0`` seeds nothing; a folder that cannot be
    written is left as it is. The machine code is checked again when loaded
    (:func:`quad_mj.sim.objcode.load`: its SHA-256, LLVM's triple, every symbol)."""
    if os.environ.get("QUAD_MJ_PREBUILT", "1") == "0" or any(k.startswith("NUMBA_") for k in os.environ):
        return 0
    try:
        import json
        import platform

        man = json.loads((PREBUILT / "MANIFEST.json").read_text())
        if man.get("cache_folder") != Path(folder).name or man.get("python") != "{}.{}".format(*sys.version_info[:2]) \
                or man.get("platform") != sys.platform or man.get("machine") != platform.machine():
            return 0
        order = {".o": 0, ".json": 1, ".compiled": 2}  # an entry's machine code before the index says it is there
        files = sorted((f for f in man.get("files", []) if Path(f).suffix in order and Path(f).name == f),
                       key=lambda f: order[Path(f).suffix])
        dst = Path(folder, "steps")
        n = 0
        for name in files:
            out = dst / name
            if out.exists():
                continue
            write_bytes(out, (PREBUILT / name).read_bytes(), durable=False)
            n += 1
        return n
    except (OSError, ValueError, AttributeError, TypeError):
        return 0


_CACHE_DIR = cache_dir() if JIT else ""
if JIT:
    _seed(_CACHE_DIR)

_READY = False


class Deferred:
    """A numba object (a jitted function, an intrinsic) that is made when numba is first needed.

    quad-mj's kernels are decorated at import, but a warm run loads its closed loop as machine code
    without numba (:mod:`quad_mj.sim.objcode`): importing numba and making ~100 dispatchers was
    half a second of every start. A ``Deferred`` stands for its numba object everywhere (module
    globals, dispatch tables, closures: its identity is the one the rest of quad-mj sees) and makes
    it on first use: a call from Python, any dispatcher attribute (``overloads``, ``compile``), or
    numba typing a function that refers to it (numba types it as the object it stands for, see
    ``_numba_type_``). ``py_func`` (the Python function) needs no numba."""

    def __init__(self, make: Callable[[], Any], py_func: Any = None) -> None:
        self._make = make
        self._obj: Any = None
        self.py_func = py_func
        if py_func is not None:
            self.__name__ = py_func.__name__
            self.__qualname__ = py_func.__qualname__
            self.__module__ = py_func.__module__
            self.__doc__ = py_func.__doc__
            self.__wrapped__ = py_func

    @property
    def made(self) -> Any:
        """The numba object (made now if it was not)."""
        if self._obj is None:  # (two threads at once may each make one: either serves, the last is kept)
            numba_ready()
            self._obj = self._make()
        return self._obj

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        obj = self._obj  # (made: one attribute read, not the property: 0.9 -> 0.6 us per call from Python)
        if obj is None:
            obj = self.made
        return obj(*args, **kwargs)

    @property
    def _numba_type_(self) -> Any:
        """numba's type of what this stands for (numba's ``typeof`` reads ``_numba_type_``: a compiled
        function that refers to a Deferred, quad-mj's or the user's own ``numba.njit``, types it so):
        a dispatcher's type, or an intrinsic's entry in the typing context's registry of globals."""
        made = self.made
        from numba.core.registry import cpu_target
        from numba.core.typing.typeof import Purpose, typeof

        try:
            return typeof(made, Purpose.constant)
        except ValueError:
            tc = cpu_target.typing_context
            tc.refresh()  # (an intrinsic made just now is in the registry from the next refresh on)
            ty = tc._get_global_type(made)
            if ty is None:
                raise
            return ty

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__") or name in ("_make", "_obj", "py_func", "_numba_type_"):
            raise AttributeError(name)
        return getattr(self.made, name)

    def __repr__(self) -> str:
        return f"<quad_mj kernel {self.__qualname__ if self.py_func is not None else self._make!r}>"


def numba_loaded() -> bool:
    """Has this process imported numba for quad-mj (a compile, or a kernel called from Python)?"""
    return _READY


def numba_ready() -> None:
    """Import numba and set up quad-mj's cache classes, once per process (see :class:`Deferred`)."""
    global _READY
    if _READY or not JIT:
        return
    _setup_numba()
    _READY = True


def _setup_numba() -> None:
    global _Cache
    from numba.core import caching

    _own = [*_roots(), (Path(_CACHE_DIR, "steps").resolve(), ("steps",))]

    def _subpath(py_file: str) -> str | None:
        """The cache sub-folder of a quad-mj source file or generated step: its package folder's
        path in the installed package, '-'-joined (``quad_mj-sim``, ``quad_mj-controllers``, ``steps``),
        the same from a checkout and from a wheel."""
        d = Path(py_file).resolve().parent
        for root, place in _own:
            if d == root or root in d.parents:
                return "-".join((*place, *d.relative_to(root).parts))
        return None
    # numba's locator of a user-given folder (public from numba 0.60 on, underscored before)
    _UserDir: Any = getattr(caching, "UserProvidedCacheLocator", None) or caching._UserProvidedCacheLocator

    class _Locator(_UserDir):
        """numba's user-directory locator, pointed at quad-mj's folder instead of ``numba.config.CACHE_DIR``.

        Two changes to numba's for a folder that is copied between machines (a CI cache): a file
        of quad-mj's (or a generated step) is cached under its folder's name, not a hash of its
        absolute path, so a checkout elsewhere finds it (the folder's own name is already the hash
        of every source, and numba's index checks each file's content); and a folder that exists
        but cannot be written (a read-only warm cache) is used for loading (what is not in it is
        compiled in memory, see :meth:`_Cache.save_overload`)."""

        def __init__(self, py_func: Any, py_file: str) -> None:
            super().__init__(py_func, py_file)
            self._cache_path = os.path.join(_CACHE_DIR, _subpath(py_file) or self.get_suitable_cache_subpath(py_file))

        @classmethod
        def from_function(cls, py_func: Any, py_file: str) -> Any:
            # skip UserProvidedCacheLocator's own check of numba.config.CACHE_DIR: ours is always set
            return super(_UserDir, cls).from_function(py_func, py_file)

        def ensure_cache_path(self) -> None:
            # numba's check writes a file there; a folder that cannot be made or written still
            # serves (loads find what is there; saves fail quietly, see _Cache.save_overload),
            # rather than numba falling back to caching beside the sources
            with contextlib.suppress(OSError):
                super().ensure_cache_path()

    class _Impl(caching.CompileResultCacheImpl):
        _locator_classes = [_Locator, *caching.CompileResultCacheImpl._locator_classes]

    class Cache(caching.FunctionCache):
        """numba's function cache in quad-mj's folder (what ``cache=True`` does, with our locator)."""

        _impl_class = _Impl

        def load_overload(self, sig: Any, target_context: Any) -> Any:
            """numba's, without its first step: ``target_context.refresh()`` imports and registers
            every implementation numba could compile with (about a second in a fresh process),
            which loading machine code does not use; a compile (on a miss) refreshes by itself.
            Only numba's runtime is set up, which the loaded code calls."""
            from numba.core.runtime import rtsys

            rtsys.initialize(target_context)
            got = self._load_overload(sig, target_context)
            if got is None and not _INLINE_PATCHED:  # a miss: numba compiles next
                _patch_inliner()
            return got

        def save_overload(self, sig: Any, data: Any) -> None:
            """numba's, except that a cache folder that cannot be written (read-only) keeps the
            compiled code in memory for this process instead of failing the run."""
            try:
                super().save_overload(sig, data)
            except OSError:
                READ_ONLY_MISSES.append(getattr(self._py_func, "__qualname__", "?"))

    _Cache = Cache


_Cache: Any = None
"""numba's function cache class in quad-mj's folder (set by :func:`numba_ready`)."""


def cache_class() -> Any:
    """:data:`_Cache`, numba set up first (for a cache of one's own, e.g. the native callback's)."""
    numba_ready()
    return _Cache


def _one_copy_per_inline() -> bool:
    """Make numba's inliner copy a callee's IR in one ``deepcopy`` instead of one per block.

    ``InlineWorker.inline_ir`` copies the callee block by block, each with a fresh memo, so
    every block copies the function's whole scope (every variable) again: quadratic in the
    size of the callee, and the callees of ``njit(inline=True)`` grow as they inline theirs
    (in the step's cold compile this copying was about a quarter of numba's time). One
    ``deepcopy`` of the blocks shares one copy of the scope: the same IR, variable for
    variable. Applied only when numba's source has the expected lines (else left alone);
    the compiled code is the same (``benchmarks/golden.py check``)."""
    import inspect
    import textwrap

    from numba.core import inline_closurecall as icc

    try:
        src = textwrap.dedent(inspect.getsource(icc.InlineWorker.inline_ir))
    except (OSError, TypeError):
        return False
    per_block = ("        for block_label, block in the_ir.blocks.items():\n"
                 "            new_block = copy.deepcopy(the_ir.blocks[block_label])\n"
                 "            kernel_copy.blocks[block_label] = new_block\n")
    if src.count(per_block) != 1 or src.count("def copy_ir(the_ir):") != 1:
        return False
    src = src.replace(per_block, "        kernel_copy.blocks = copy.deepcopy(the_ir.blocks)\n")
    ns: dict[str, Any] = {}
    exec(compile(src, icc.__file__, "exec"), icc.__dict__, ns)  # noqa: S102  (numba's own function, one line changed)
    icc.InlineWorker.numba_inline_ir = icc.InlineWorker.inline_ir  # numba's own (for comparisons)
    icc.InlineWorker.inline_ir = ns["inline_ir"]
    return True


def _patch_inliner() -> None:
    """:func:`_one_copy_per_inline`, once per process, before quad-mj's first compile (a cache miss):
    a warm run, which only loads machine code, skips importing numba's inliner and reading its
    source (about 0.1 s of every warm start)."""
    global FAST_INLINE, _INLINE_PATCHED
    if not _INLINE_PATCHED:
        _INLINE_PATCHED = True
        FAST_INLINE = _one_copy_per_inline()


def _make_dispatcher(fn: Any, inline: bool) -> Any:
    import numba

    d = numba.njit(nogil=True, inline="always" if inline else "never")(fn)
    d._cache = _Cache(d.py_func)  # what cache=True does (Dispatcher.enable_caching), with our locator
    return d


def njit(fn: F | None = None, *, inline: bool = False) -> Any:
    """Compile ``fn`` in nopython mode (GIL released), cached in quad-mj's own folder.

    ``@njit(inline=True)``: numba inlines the function into its compiled callers
    (``inline='always'``): no call, no array arguments passed and reference-counted per call.
    The dispatcher is made when numba is first needed (:class:`Deferred`); with numba off
    (``QUAD_MJ_NO_JIT=1``) ``fn`` itself is returned."""
    if fn is None:
        return lambda f: njit(f, inline=inline)
    if not JIT:
        return fn
    f = fn
    return Deferred(lambda: _make_dispatcher(f, inline), f)


def deferred(make: Callable[[], Any]) -> Any:
    """A numba object other than a jitted function (an ``intrinsic``), made by ``make()`` once numba
    is needed (:class:`Deferred`); ``make()`` itself with numba off."""
    return Deferred(make) if JIT else make()


__all__ = ["njit", "deferred", "Deferred", "JIT", "cache_dir", "active_dir", "numba_ready", "numba_loaded",
           "cache_class"]
