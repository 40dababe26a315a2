"""Build the Crazyflie firmware's Python bindings (``cffirmware``) into quad-mj's cache.

``quad-mj firmware build [--source DIR]`` and :func:`build_bindings`:

1. find the firmware tree (:func:`find_source`: ``--source``, else ``$QUAD_MJ_CF_FIRMWARE``,
   else ``../shared/vendor/crazyflie-firmware`` next to the quad-mj checkout when present, or next to
   one or two folders above it);
2. hash its content (every file's relative path and bytes) and the running Python's ABI
   (the extension is built for it): the build folder is
   ``<quad-mj cache>/firmware/<hash>/`` (the cache base of :func:`quad_mj.jit.cache_dir`:
   ``$QUAD_MJ_CACHE_DIR`` or ``$XDG_CACHE_HOME/quad-mj``);
3. when that folder holds a finished build, do nothing (a no-op second call);
4. else copy the tree into a fresh folder beside it and run the firmware's own recipe there
   (``make cf2_defconfig && make -C build silentoldconfig && make bindings_python``, with
   ``PYTHON`` this interpreter), then rename the folder into place: a failed or interrupted
   build leaves no half-written entry, and the source tree is never written.

Missing tools or tree are refused before anything is copied, in one line naming the fix
(:class:`FirmwareError`, exit code 2 on the command line).
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.util
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

from quad_mj.errors import QuadMjError

__all__ = ["FirmwareError", "BuildResult", "find_source", "check_tree", "check_tools", "tree_hash", "build_dir",
           "build_bindings", "built_bindings", "ENV_SOURCE", "CLONE_HINT"]

ENV_SOURCE = "QUAD_MJ_CF_FIRMWARE"
"""Environment variable naming the firmware tree (when ``--source`` is not given)."""
CLONE_HINT = "git clone --recursive https://github.com/bitcraze/crazyflie-firmware"
_CHECKOUT = Path(__file__).resolve().parents[3]
VENDORED = [p / "shared" / "vendor" / "crazyflie-firmware" for p in _CHECKOUT.parents[:3]]
"""Where a firmware tree is looked for last: ``../shared/vendor/crazyflie-firmware`` from the checkout
(or from one or two folders above it, for a git worktree kept in a sub-folder)."""
_NEEDED = ("Makefile", "bindings/cffirmware.i", "bindings/setup.py", "src/modules/src/controller/controller_pid.c")
_DONE = "quad-mj-build.txt"


class FirmwareError(QuadMjError):
    """The firmware tree or a build tool is missing, or the build failed (one line, the fix in it)."""


@dataclasses.dataclass(frozen=True)
class BuildResult:
    """A built ``cffirmware``: ``path`` is the folder to put on ``sys.path`` (the tree copy's ``build/``)."""

    source: Path
    path: Path
    key: str
    built: bool
    """True when this call built it, False when the cache already held it."""
    seconds: float


def find_source(source: str | Path | None = None) -> Path:
    """The firmware tree: ``source``, else ``$QUAD_MJ_CF_FIRMWARE``, else the vendored tree next to the checkout.

    Raises:
      FirmwareError: none given and none found, or the one given is not a firmware tree.
    """
    if source is not None:
        return check_tree(Path(source).expanduser(), "--source")
    env = os.environ.get(ENV_SOURCE)
    if env:
        return check_tree(Path(env).expanduser(), f"${ENV_SOURCE}")
    for v in VENDORED:
        if v.is_dir():
            return check_tree(v, "the vendored tree")
    raise FirmwareError(f"firmware: no Crazyflie firmware tree: pass --source DIR or set {ENV_SOURCE} "
                        f"(get one with '{CLONE_HINT}')")


def check_tree(p: Path, where: str) -> Path:
    """``p`` resolved, when it is a firmware tree with the bindings' sources (else FirmwareError naming ``where``)."""
    if not p.is_dir():
        raise FirmwareError(f"firmware: {where}: '{p}' is not a folder (get the tree with '{CLONE_HINT}')")
    missing = [f for f in _NEEDED if not (p / f).is_file()]
    if missing:
        raise FirmwareError(f"firmware: {where}: '{p}' is not a Crazyflie firmware tree with Python bindings "
                            f"(no {missing[0]}; get one with '{CLONE_HINT}')")
    return p.resolve()


def check_tools() -> None:
    """Refuse, naming the fix, when swig, make, a C compiler, setuptools or the Python headers are missing."""
    if shutil.which("swig") is None:
        raise FirmwareError("firmware: swig not found on PATH: install it (apt-get install swig, brew install swig "
                            "or conda install swig)")
    if shutil.which("make") is None:
        raise FirmwareError("firmware: make not found on PATH: install it (apt-get install make)")
    cc = os.environ.get("CC") or sysconfig.get_config_var("CC") or "cc"
    if shutil.which(cc.split()[0]) is None and shutil.which("cc") is None:
        raise FirmwareError(f"firmware: no C compiler ('{cc.split()[0]}' not found on PATH): install one "
                            "(apt-get install build-essential, or set CC)")
    if importlib.util.find_spec("setuptools") is None:  # (the firmware's bindings/setup.py imports it)
        raise FirmwareError(f"firmware: the bindings' setup.py needs setuptools, which {sys.executable} cannot "
                            "import: install it (pip install setuptools; a venv of Python 3.12+ or one made "
                            "--without-pip has none)")
    inc = Path(sysconfig.get_paths()["include"]) / "Python.h"
    if not inc.is_file():
        raise FirmwareError(f"firmware: the Python headers are missing ({inc}): install them "
                            "(apt-get install python3-dev)")


def tree_hash(src: Path) -> str:
    """sha256 of the tree (relative paths and contents, in sorted order) and this Python's ABI, 16 hex digits."""
    h = hashlib.sha256()
    h.update(str(sysconfig.get_config_var("EXT_SUFFIX")).encode())
    for f in sorted(p for p in src.rglob("*") if p.is_file() and ".git" not in p.relative_to(src).parts):
        h.update(f.relative_to(src).as_posix().encode() + b"\0")
        h.update(f.read_bytes())
        h.update(b"\0")
    return h.hexdigest()[:16]


def cache_base() -> Path:
    """``<quad-mj cache>/firmware`` (next to the numba cache folders of :func:`quad_mj.jit.cache_dir`)."""
    from quad_mj.jit import cache_dir

    return Path(cache_dir()).parent / "firmware"


def build_dir(key: str) -> Path:
    """The folder of the build with hash ``key``."""
    return cache_base() / key


def built_bindings(source: str | Path | None = None) -> Path | None:
    """The ``build/`` folder holding ``cffirmware`` for the tree (:func:`find_source`), or None when not built."""
    src = find_source(source)
    d = build_dir(tree_hash(src))
    return d / "cf" / "build" if (d / _DONE).is_file() else None


def _run(cmd: list[str], cwd: Path, log: Path, env: dict[str, str]) -> None:
    with log.open("a") as fh:
        fh.write(f"$ {' '.join(cmd)}\n")
        fh.flush()
        r = subprocess.run(cmd, cwd=cwd, stdout=fh, stderr=subprocess.STDOUT, env=env)
    if r.returncode != 0:
        tail = [ln for ln in log.read_text(errors="replace").splitlines() if ln.strip()][-1:] or [""]
        raise FirmwareError(f"firmware: '{' '.join(cmd)}' failed (exit {r.returncode}): {tail[0][:300]} "
                            f"(full log: {log})")


def build_bindings(source: str | Path | None = None, log: bool = False) -> BuildResult:
    """Build (or find in the cache) the bindings of the tree :func:`find_source` picks.

    log: print a line per stage to stderr.

    Raises:
      FirmwareError: no tree, a missing tool, or a failed build (the line names the make step and its log).
    """
    t0 = time.perf_counter()
    src = find_source(source)
    key = tree_hash(src)
    final = build_dir(key)
    if (final / _DONE).is_file():
        return BuildResult(src, final / "cf" / "build", key, False, time.perf_counter() - t0)
    check_tools()
    final.parent.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=f".{key}-", dir=final.parent))
    try:
        tree = work / "cf"
        if log:
            print(f"firmware: copying {src} into {final}", file=sys.stderr, flush=True)
        shutil.copytree(src, tree, symlinks=True, ignore=shutil.ignore_patterns(".git"))
        for p in [tree, *tree.rglob("*")]:  # a read-only source gives read-only copies: the build writes in them
            if not p.is_symlink():
                p.chmod(p.stat().st_mode | 0o200)
        shutil.rmtree(tree / "build", ignore_errors=True)  # never reuse a build the source carried
        env = {**os.environ, "PYTHON": sys.executable}
        logf = final.parent / f"{key}-build.log"
        logf.write_text("")
        steps = (["make", "cf2_defconfig"], ["make", "-C", "build", "silentoldconfig"],
                 ["make", f"PYTHON={sys.executable}", "bindings_python"])
        for cmd in steps:
            if log:
                print(f"firmware: {' '.join(cmd[:1] + cmd[-1:])}", file=sys.stderr, flush=True)
            _run(cmd, tree, logf, env)
        if not any((tree / "build").glob("_cffirmware*.so")) or not (tree / "build" / "cffirmware.py").is_file():
            raise FirmwareError(f"firmware: the build finished without build/_cffirmware*.so (log: {logf})")
        (work / _DONE).write_text(f"source {src}\nkey {key}\npython {sys.executable}\n")
        try:
            work.rename(final)
        except OSError:  # another process finished the same build first: keep its copy
            if not (final / _DONE).is_file():
                raise
            shutil.rmtree(work, ignore_errors=True)
        work = final
    finally:
        if work != final:
            shutil.rmtree(work, ignore_errors=True)
    return BuildResult(src, final / "cf" / "build", key, True, time.perf_counter() - t0)
