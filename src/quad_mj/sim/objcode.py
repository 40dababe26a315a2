"""The native callback's machine code, kept beside numba's cache and loaded without numba.

A warm run used to load numba (0.3-0.5 s of imports), make a hundred dispatchers and let numba's cache
load the step's callback: most of a warm ``quad-mj run`` that flies for 0.2 s. The callback is
one self-contained object file (its step and every kernel inlined or linked into it; it finds
its arrays through the registry symbol, :mod:`quad_mj.sim.native`), so when numba compiles it
(:meth:`save`), its object code is also written to the cache folder's ``steps/`` as
``native-<key>.o`` with a small JSON of what it needs; a later process loads it with llvmlite
alone (:func:`load`): the same bytes of machine code numba's cache would have loaded, linked the
same way (numba's helper functions, its runtime, the Python C-API, libm, the registry).

What is checked before a load, else the caller falls back to numba (which loads or compiles as
always): the sidecar's format, the SHA-256 of the object, the host (LLVM's process triple, CPU name
and features, and every ``NUMBA_*`` variable of the environment, which can change numba's code),
and that every symbol the object leaves undefined resolves in this process (and is not one of numba's
allocations: a callback whose step allocates loads through numba, which sets up its runtime). ELF (Linux) only:
elsewhere :func:`load` returns None. This module holds no kernel and changes no machine code; it is
left out of the cache folder's key (:data:`quad_mj.jit._NEVER_COMPILED`), the sidecar carries its
own format number.
"""

from __future__ import annotations

import ctypes
import functools
import glob
import hashlib
import importlib.machinery
import importlib.util
import json
import os
import struct
import sys
from pathlib import Path
from typing import Any

from quad_mj._atomic import write_bytes

__all__ = ["save", "load", "exists", "host", "host_matches", "undefined_symbols", "Loaded", "PORTABLE_CPU"]

FORMAT = 1
_NRT_RELEASE = frozenset({"NRT_Free", "NRT_MemInfo_call_dtor"})
"""numba's runtime functions a callback may call without numba having set its runtime up: the release
of memory it did not allocate (every callback links them; a step that allocates nothing never calls
them). A callback that needs any other (an allocation) is loaded through numba."""
_ENGINES: list[Any] = []  # keeps every loaded object's engine (and so its code) alive


def _paths(folder: Path, key: str) -> tuple[Path, Path]:
    return folder / f"native-{key}.o", folder / f"native-{key}.json"


def _llvm() -> Any:
    import llvmlite.binding as llvm

    try:  # llvmlite before 0.45 needs it; later ones raise
        llvm.initialize()
    except RuntimeError:
        pass
    llvm.initialize_native_target()
    llvm.initialize_native_asmprinter()
    return llvm


def host() -> dict[str, Any]:
    """What machine code compiled here depends on: LLVM's triple, the CPU name and features numba
    compiles for (``NUMBA_CPU_NAME`` / ``NUMBA_CPU_FEATURES`` or the host's), and the ``NUMBA_*``
    environment."""
    llvm = _llvm()
    env = {k: v for k, v in sorted(os.environ.items()) if k.startswith("NUMBA_")}
    try:
        features = llvm.get_host_cpu_features().flatten()
    except RuntimeError:
        features = ""
    cpu = env.get("NUMBA_CPU_NAME") or llvm.get_host_cpu_name()
    if cpu == PORTABLE_CPU and "NUMBA_CPU_FEATURES" not in env:
        features = ""  # (numba compiles for the generic CPU without features unless told otherwise)
    return {"triple": llvm.get_process_triple(), "cpu": cpu, "features": env.get("NUMBA_CPU_FEATURES") or features,
            "env": env}


PORTABLE_CPU = "generic"
"""The CPU name of machine code that runs on every CPU of its LLVM triple (``NUMBA_CPU_NAME=generic``:
the prebuilt closed loops, :data:`quad_mj.jit.PREBUILT`)."""
_PYTHON = "{}.{}".format(*sys.version_info[:2])
_CPU_VARS = ("NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES")


def host_matches(built: Any) -> bool:
    """May machine code compiled for ``built`` (a sidecar's :func:`host`) run here? When it is this host
    exactly, or when it was compiled for the generic CPU of this host's triple (no CPU features) and
    this process sets no ``NUMBA_*`` variable but those it was compiled with, CPU aside (a process that
    names a CPU gets code for that CPU). (The generic CPU's code gives the same numbers:
    numba allows no floating-point contraction or reassociation without ``fastmath``, which quad-mj's
    kernels do not use; benchmarks/golden.py checks the paper's logs through it.)"""
    here = host()
    if built == here:
        return True
    if not isinstance(built, dict) or built.get("cpu") != PORTABLE_CPU or built.get("triple") != here["triple"]:
        return False

    env = built.get("env")
    if not isinstance(env, dict):
        return False
    return {k: v for k, v in env.items() if k not in _CPU_VARS} == here["env"]


def undefined_symbols(obj: bytes) -> list[str] | None:
    """The symbols an ELF64 little-endian relocatable object leaves undefined (sorted); None if
    ``obj`` is not one."""
    if obj[:4] != b"\x7fELF" or obj[4] != 2 or obj[5] != 1:
        return None
    try:
        shoff, = struct.unpack_from("<Q", obj, 0x28)
        shentsize, shnum = struct.unpack_from("<HH", obj, 0x3A)
        secs = [struct.unpack_from("<IIQQQQIIQQ", obj, shoff + i * shentsize) for i in range(shnum)]
        out: set[str] = set()
        for _name, typ, _f, _a, off, size, link, _i, _al, entsize in secs:
            if typ != 2:  # SHT_SYMTAB
                continue
            stroff = secs[link][4]
            for j in range(1, size // entsize):
                st_name, st_info, _other, st_shndx = struct.unpack_from("<IBBH", obj, off + j * entsize)
                if st_shndx == 0 and st_name and (st_info >> 4) in (1, 2):  # undefined, global or weak
                    end = obj.index(b"\0", stroff + st_name)
                    out.add(obj[stroff + st_name:end].decode())
        return sorted(out)
    except (struct.error, ValueError, IndexError, UnicodeDecodeError):
        return None


def exists(folder: str | Path, key: str) -> bool:
    """Is the callback ``key``'s sidecar in ``folder`` (not checked against this host)?"""
    return _paths(Path(folder), key)[1].exists()


def save(folder: str | Path, key: str, obj: bytes, symbol: str) -> bool:
    """Keep the object code ``obj`` of the callback ``key`` (entry point ``symbol``) in ``folder``;
    False (nothing written) where it is not an ELF object or the folder cannot be written."""
    undef = undefined_symbols(obj)
    if undef is None:
        return False
    folder = Path(folder)
    o, j = _paths(folder, key)
    meta = {"format": FORMAT, "symbol": symbol, "sha256": hashlib.sha256(obj).hexdigest(), "undefined": undef,
            "host": host(), "python": _PYTHON}
    try:
        for path, data in ((o, obj), (j, json.dumps(meta, indent=1).encode())):
            write_bytes(path, data, durable=False)  # the .json last: a reader that finds it finds the whole .o
    except OSError:
        return False
    return True


@functools.cache
def _numba_helpers() -> dict[str, int]:
    """numba's C helpers and runtime functions by the symbol names its machine code calls them by
    (``numba_*``, ``NRT_*``): from its extension modules, loaded by path when numba itself is not
    imported (they are plain C; importing the numba package is what costs)."""
    found: dict[str, int] = {}
    spec = importlib.util.find_spec("numba")
    if spec is None or not spec.submodule_search_locations:
        return found
    base = spec.submodule_search_locations[0]
    for name, pattern, prefix in (("numba._helperlib", "_helperlib.*", "numba_"),
                                  ("numba.core.runtime._nrt_python", "core/runtime/_nrt_python.*", "NRT_")):
        mod = sys.modules.get(name)
        if mod is None:
            files = [f for f in glob.glob(os.path.join(base, pattern))
                     if f.endswith(tuple(importlib.machinery.EXTENSION_SUFFIXES))]
            if not files:
                continue
            loader = importlib.machinery.ExtensionFileLoader(name, files[0])
            s = importlib.util.spec_from_file_location(name, files[0], loader=loader)
            if s is None:
                continue
            mod = importlib.util.module_from_spec(s)
            loader.exec_module(mod)
        for k, addr in getattr(mod, "c_helpers", {}).items():
            found[k if k.startswith("_") else prefix + k] = int(addr)
    return found


def _in_process(name: str) -> int | None:
    """The address of a symbol of the process (the Python C-API, libm, ...), or None."""
    try:
        return ctypes.addressof(ctypes.c_char.in_dll(ctypes.pythonapi, name))
    except ValueError:
        return None


class Loaded:
    """A callback loaded from its sidecar: ``address`` of its C entry point (kept alive by the module)."""

    def __init__(self, address: int, path: Path) -> None:
        self.address = address
        self.path = path


def load(folder: str | Path, key: str, symbols: dict[str, int]) -> Loaded | None:
    """The callback ``key`` from ``folder`` (see the module), its own symbols ``symbols`` (name:
    address, e.g. the registry) given; None when there is none, or it does not match this host, or a
    symbol it needs does not resolve, or ``QUAD_MJ_OBJCODE=0`` is set (the caller then builds it with numba,
which loads numba's own cache of it)."""
    if os.environ.get("QUAD_MJ_OBJCODE", "1") == "0":
        return None
    o, j = _paths(Path(folder), key)
    try:
        meta = json.loads(j.read_text())
        obj = o.read_bytes()
    except (OSError, ValueError):
        return None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT or not isinstance(meta.get("symbol"), str):
        return None
    if hashlib.sha256(obj).hexdigest() != meta.get("sha256") or not host_matches(meta.get("host")) \
            or meta.get("python", _PYTHON) != _PYTHON:
        return None
    llvm = _llvm()
    undefined = meta.get("undefined") or []
    if any(n.startswith(("NRT_", "_nrt")) and n not in _NRT_RELEASE for n in undefined):
        return None  # it allocates (a user's kernel): numba sets its runtime up first
    for name in undefined:
        if name in symbols:
            addr: int | None = symbols[name]
        elif llvm.address_of_symbol(name):
            continue
        elif name.startswith(("numba_", "NRT_", "_nrt")):
            addr = _numba_helpers().get(name)
        else:
            addr = _in_process(name)
        if not addr:
            return None
        llvm.add_symbol(name, addr)
    try:
        tm = llvm.Target.from_default_triple().create_target_machine(jit=True)
        engine = llvm.create_mcjit_compiler(llvm.parse_assembly(""), tm)
        engine.add_object_file(llvm.ObjectFileRef.from_data(obj))
        engine.finalize_object()
        address = engine.get_function_address(meta["symbol"])
    except Exception:  # noqa: BLE001  (whatever llvmlite refuses: numba builds it instead)
        return None
    if not address:
        return None
    _ENGINES.append(engine)
    return Loaded(int(address), o)


_PUBLISH: Any = None


def publisher() -> Any:
    """``publish(table_address, i, value)``: ``table[i] = value`` between two sequentially consistent
    fences (what the native callback, reading after its own fence, sees with the words written
    before), compiled once from four lines of LLVM IR: no numba."""
    global _PUBLISH
    if _PUBLISH is None:
        from llvmlite import ir

        llvm = _llvm()
        i64 = ir.IntType(64)
        m = ir.Module(name="quad_mj_publish")
        m.triple = llvm.get_process_triple()
        f = ir.Function(m, ir.FunctionType(ir.VoidType(), [i64.as_pointer(), i64, i64]), name="quad_mj_publish")
        b = ir.IRBuilder(f.append_basic_block())
        t, i, v = f.args
        b.fence("seq_cst")
        b.store(v, b.gep(t, [i]))
        b.fence("seq_cst")
        b.ret_void()
        tm = llvm.Target.from_default_triple().create_target_machine(jit=True)
        engine = llvm.create_mcjit_compiler(llvm.parse_assembly(str(m)), tm)
        engine.finalize_object()
        _ENGINES.append(engine)
        fn = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_int64, ctypes.c_int64)
        _PUBLISH = fn(engine.get_function_address("quad_mj_publish"))
    return _PUBLISH
