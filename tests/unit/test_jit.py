"""numba without side effects: quad-mj caches its kernels in its own folder and leaves
numba's process-wide cache settings, and so other libraries' caching, as they were."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from quad_mj import jit

pytestmark = pytest.mark.skipif(not jit.JIT, reason="QUAD_MJ_NO_JIT is set")

_PROBE = textwrap.dedent(
    """
    import json, os, sys
    sys.path.insert(0, sys.argv[1])
    import numba
    from quad_mj import jit
    from quad_mj.controllers.sliding import sig  # a quad-mj kernel: compiled and cached on first call
    import userlib
    before = jit.FAST_INLINE
    sig(-0.5, 0.5)
    userlib.twice(2.0)
    quad_mj_files = sorted(str(p) for p in __import__("pathlib").Path(jit.cache_dir()).rglob("*.nbi"))
    print(json.dumps({"env": os.environ.get("NUMBA_CACHE_DIR"), "config": numba.config.CACHE_DIR,
                      "quad_mj_dir": jit.cache_dir(), "quad_mj_files": quad_mj_files,
                      "inline": [before, jit.FAST_INLINE]}))
    """
)


def _probe(tmp_path: Path, env_extra: dict[str, str]) -> dict:
    lib = tmp_path / "lib"
    lib.mkdir()
    (lib / "userlib.py").write_text("import numba\n\n@numba.njit(cache=True)\ndef twice(x):\n    return 2.0 * x\n")
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(QUAD_MJ_CACHE_DIR=str(tmp_path / "qm"), **env_extra)
    out = subprocess.run([sys.executable, "-c", _PROBE, str(lib)], env=env, capture_output=True, text=True,
                         timeout=300, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.cold_cache
def test_other_numba_code_caches_where_numba_puts_it(tmp_path: Path) -> None:
    r = _probe(tmp_path, {})
    assert r["env"] is None and r["config"] == "", "quad-mj changed numba's process-wide cache setting"
    assert list((tmp_path / "lib" / "__pycache__").glob("userlib.twice-*.nbi")), "user function not cached in-tree"
    assert not any("userlib" in f for f in r["quad_mj_files"]), "user function cached in quad-mj's folder"
    assert r["quad_mj_dir"].startswith(str(tmp_path / "qm"))
    assert any(Path(f).name.startswith("sliding.sig-") for f in r["quad_mj_files"]), "quad-mj kernel not cached"
    # numba's inliner is made to copy each callee once by quad-mj's first compile, not on import
    assert r["inline"] == [False, True]


@pytest.mark.cold_cache
def test_a_user_numba_cache_dir_is_respected_and_quad_mj_keeps_its_own(tmp_path: Path) -> None:
    user_cache = tmp_path / "usercache"
    r = _probe(tmp_path, {"NUMBA_CACHE_DIR": str(user_cache)})
    assert r["env"] == str(user_cache) and r["config"] == str(user_cache)
    assert list(user_cache.rglob("userlib.twice-*.nbi")), "user function not cached in NUMBA_CACHE_DIR"
    assert not list(user_cache.rglob("sliding.*.nbi")), "quad-mj kernel cached in the user's folder"
    assert any(Path(f).name.startswith("sliding.sig-") for f in r["quad_mj_files"]), "quad-mj kernel not cached"


def test_a_step_being_compiled_elsewhere_is_waited_for(tmp_path: Path) -> None:
    """stepgen.compile_lock: while another process holds a step's lock, taking it waits until that
    process lets go (then the step is loaded from the cache, not compiled a second time)."""
    import threading
    import time

    from quad_mj.sim.stepgen import compile_lock

    holder = tmp_path / "held"
    release = tmp_path / "release"
    code = textwrap.dedent(f"""
        import pathlib, time
        from quad_mj.sim.stepgen import compile_lock
        with compile_lock("quad_mj_step_test"):
            pathlib.Path({str(holder)!r}).write_text("1")
            while not pathlib.Path({str(release)!r}).exists():
                time.sleep(0.01)
    """)
    child = subprocess.Popen([sys.executable, "-c", code])
    try:
        for _ in range(3000):
            if holder.exists() or child.poll() is not None:
                break
            time.sleep(0.01)
        assert holder.exists(), "the other process never took the lock"
        got = threading.Event()

        def take() -> None:
            with compile_lock("quad_mj_step_test"):
                got.set()

        t = threading.Thread(target=take)
        t.start()
        assert not got.wait(0.5), "the lock was taken while another process held it"
        release.write_text("1")
        assert got.wait(30), "the lock was never handed over"
        t.join()
        with compile_lock("quad_mj_step_other"):  # another step's lock is another lock
            pass
    finally:
        release.write_text("1")
        child.wait(30)
        for name in ("quad_mj_step_test", "quad_mj_step_other"):
            (Path(jit.active_dir()) / "steps" / f"{name}.lock").unlink(missing_ok=True)
    assert child.returncode == 0


_LAZY = textwrap.dedent(
    """
    import json, sys
    import quad_mj.config, quad_mj.sim.runner, quad_mj.controllers.crazyflie  # every kernel module, via the runner
    from quad_mj import jit
    from quad_mj.controllers.sliding import sig
    after_import = "numba" in sys.modules
    import numba

    @numba.njit
    def user(x):  # a user's own numba function calling a quad-mj kernel, compiled before quad-mj needs numba
        return sig(x, 0.5)

    print(json.dumps({"after_import": after_import, "kind": type(sig).__name__, "ready_before": jit.numba_loaded(),
                      "user": user(2.0), "python": sig.py_func(2.0, 0.5), "ready": jit.numba_loaded(),
                      "name": sig.__qualname__, "doc": bool(sig.__doc__)}))
    """
)


def test_kernels_are_made_when_numba_is_first_needed() -> None:
    """Importing quad-mj's kernels imports no numba; a user's numba function that calls one compiles."""
    r = subprocess.run([sys.executable, "-c", _LAZY], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    got = json.loads(r.stdout.strip().splitlines()[-1])
    assert got["after_import"] is False and got["kind"] == "Deferred" and got["ready_before"] is False
    assert got["user"] == got["python"] and got["ready"] is True
    assert got["name"] == "sig" and got["doc"]


def test_numbas_version_is_read_as_importlib_metadata_reads_it() -> None:
    """The cache folder's name carries numba's version, read from its dist-info without importlib.metadata
    (40-80 ms of a start): the same string, or every process would name another folder."""
    from importlib.metadata import version

    assert jit._numba_version() == version("numba")


def test_the_cache_key_covers_every_source_but_the_modules_left_out(tmp_path: Path) -> None:
    """The key lists every .py of the package and of controllers/ (by its place in the installed package),
    never a __pycache__ file, never one of jit._NEVER_COMPILED: the files an rglob would find."""
    files = jit._source_files()
    expected: set[str] = set()
    for root, place in jit._roots():
        for f in root.rglob("*.py"):
            rel = "/".join((*place[1:], *f.relative_to(root).parts))
            if "__pycache__" not in rel and rel not in jit._NEVER_COMPILED \
                    and rel.split("/", 1)[0] not in jit._NEVER_COMPILED:
                expected.add(rel)
    assert set(files) == expected and list(files) == sorted(files)
    assert {"sim/step.py", "controllers/sliding.py", "vehicle/airframe.py", "jit.py"} <= set(files)
    assert not any(k.startswith(("analysis/", "studies/", "apps/")) for k in files)
