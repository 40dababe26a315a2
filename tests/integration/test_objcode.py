"""The closed loop's machine code loaded without numba (quad_mj.sim.objcode): a warm run imports no
numba and flies the same numbers, a sidecar that does not match this host or its object is never
loaded, a folder without one gets it from numba's cache, and a raising step is still recorded."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from quad_mj import jit
from quad_mj.sim import objcode
from quad_mj.sim.registry import _TABLE, SYMBOL

pytestmark = pytest.mark.skipif(not jit.JIT or not sys.platform.startswith("linux"),
                                reason="object code is kept for numba's ELF objects (Linux)")

FLY = textwrap.dedent("""
    import json, sys
    import numpy as np
    import quad_mj
    from quad_mj import jit
    r = quad_mj.run("paper", overrides={"sim.duration": 0.5, "drag.body": True})
    np.savez(sys.argv[1], **{k: np.asarray(v) for k, v in r.log.items()})
    print(json.dumps({"numba": "numba" in sys.modules, "loaded": jit.numba_loaded(),
                      "verdict": r.metrics["verdict"]}))
""")


def _fly(tmp_path: Path, name: str, **env: str) -> tuple[dict, dict[str, np.ndarray]]:
    out = tmp_path / f"{name}.npz"
    r = subprocess.run([sys.executable, "-c", FLY, str(out)], capture_output=True, text=True,
                       env={**os.environ, **env}, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    with np.load(out) as z:
        return json.loads(r.stdout.strip().splitlines()[-1]), {k: z[k] for k in z.files}


@pytest.fixture(scope="module")
def sidecar() -> tuple[Path, str]:
    """The callback of the paper's step with body drag, compiled or loaded in this process: its steps folder
    and key (a step numba compiles on this machine: the prebuilt ones, quad_mj.jit.PREBUILT, have no
    effects on, and their sidecars hold the generic CPU's code with no numba cache beside it)."""
    from quad_mj.api import make_config
    from quad_mj.sim import native
    from quad_mj.sim.simulation import Simulation

    sim = Simulation(make_config("paper", overrides={"sim.duration": 0.05, "drag.body": True}))
    assert sim.native  # builds the callback (compiles it, or loads it)
    folder, key = Path(jit.active_dir(), "steps"), native._step_key(sim.step_function)
    assert objcode.exists(folder, key), "no sidecar was written"
    return folder, key


def test_a_warm_run_imports_no_numba_and_flies_what_numba_flies(sidecar: tuple[Path, str], tmp_path: Path) -> None:
    free, free_log = _fly(tmp_path, "free")
    via, via_log = _fly(tmp_path, "via_numba", QUAD_MJ_OBJCODE="0")
    assert free == {"numba": False, "loaded": False, "verdict": "tracked"}
    assert via == {"numba": True, "loaded": True, "verdict": "tracked"}
    assert sorted(free_log) == sorted(via_log)
    for k in free_log:
        assert free_log[k].tobytes() == via_log[k].tobytes(), k


def test_the_undefined_symbols_are_read_from_the_object(sidecar: tuple[Path, str]) -> None:
    folder, key = sidecar
    obj = (folder / f"native-{key}.o").read_bytes()
    meta = json.loads((folder / f"native-{key}.json").read_text())
    undef = objcode.undefined_symbols(obj)
    assert undef == meta["undefined"]
    assert SYMBOL in undef and "exp" in undef  # the registry, and libm for the RBF networks
    assert objcode.undefined_symbols(b"not an object at all") is None
    assert objcode.undefined_symbols(obj[:40]) is None  # a truncated header


def _copy(sidecar: tuple[Path, str], to: Path) -> tuple[Path, Path]:
    folder, key = sidecar
    to.mkdir()
    o, j = (shutil.copy(folder / f"native-{key}{ext}", to / f"native-{key}{ext}") for ext in (".o", ".json"))
    return Path(o), Path(j)


def test_a_matching_sidecar_loads_and_every_mismatch_is_refused(sidecar: tuple[Path, str], tmp_path: Path,
                                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    _, key = sidecar
    sym = {SYMBOL: _TABLE.ctypes.data}
    o, j = _copy(sidecar, tmp_path / "ok")
    got = objcode.load(o.parent, key, sym)
    assert got is not None and got.address > 0
    meta = json.loads(j.read_text())

    def variant(name: str, change: dict | None = None, obj: bytes | None = None) -> Path:
        o2, j2 = _copy(sidecar, tmp_path / name)
        if change is not None:
            j2.write_text(json.dumps({**meta, **change}))
        if obj is not None:
            o2.write_bytes(obj)
        return o2.parent

    data = o.read_bytes()
    assert objcode.load(variant("format", {"format": 99}), key, sym) is None
    assert objcode.load(variant("cpu", {"host": {**meta["host"], "cpu": "another-cpu"}}), key, sym) is None
    assert objcode.load(variant("env", {"host": {**meta["host"], "env": {"NUMBA_OPT": "0"}}}), key, sym) is None
    flipped = data[:100] + bytes([data[100] ^ 1]) + data[101:]
    assert objcode.load(variant("bytes", obj=flipped), key, sym) is None  # the SHA-256 no longer matches
    assert objcode.load(variant("symbol", {"undefined": [*meta["undefined"], "quad_mj_no_such_symbol"]}), key,
                        sym) is None
    alloc = [*meta["undefined"], "NRT_MemInfo_alloc_safe_aligned"]  # a step that allocates: numba's runtime first
    assert objcode.load(variant("alloc", {"undefined": alloc}), key, sym) is None
    assert objcode.load(variant("json", None), "another-key", sym) is None
    (tmp_path / "json" / f"native-{key}.json").write_text("{not json")
    assert objcode.load(tmp_path / "json", key, sym) is None
    monkeypatch.setenv("NUMBA_CPU_NAME", "another-cpu")  # the host as numba would compile for it has changed
    assert objcode.load(o.parent, key, sym) is None
    monkeypatch.delenv("NUMBA_CPU_NAME")
    monkeypatch.setenv("QUAD_MJ_OBJCODE", "0")
    assert objcode.load(o.parent, key, sym) is None


def test_save_refuses_what_is_not_an_elf_object_and_writes_nothing(tmp_path: Path) -> None:
    assert objcode.save(tmp_path / "steps", "k", b"\x00" * 64, "sym") is False
    assert not (tmp_path / "steps").exists()


def test_a_folder_without_the_sidecar_gets_it_from_numbas_cache(sidecar: tuple[Path, str], tmp_path: Path) -> None:
    folder, key = sidecar
    base = tmp_path / "cache"
    copy = base / Path(jit.active_dir()).name
    shutil.copytree(Path(jit.active_dir()), copy, ignore=shutil.ignore_patterns("*.lock"))
    for f in (copy / "steps").glob(f"native-{key}.*"):
        f.unlink()
    first, log1 = _fly(tmp_path, "first", QUAD_MJ_CACHE_DIR=str(base))
    assert first["numba"]  # loaded through numba's cache (nothing compiled) ...
    assert (copy / "steps" / f"native-{key}.o").read_bytes() == (folder / f"native-{key}.o").read_bytes()
    second, log2 = _fly(tmp_path, "second", QUAD_MJ_CACHE_DIR=str(base))
    assert not second["numba"]  # ... and the next run without it
    assert all(log1[k].tobytes() == log2[k].tobytes() for k in log1)


RAISER = textwrap.dedent("""
    import json, sys
    import mujoco
    import numpy as np
    from quad_mj.jit import njit
    from quad_mj.sim import native

    @njit
    def raiser(qpos, qvel, xmat, xfrc, ctrl, afrc, lanes, W, X, clock, dt):
        clock[0] += 1
        if clock[1] != 0:
            clock[3] = clock[0] // clock[2]  # clock[2] = 0: an integer division by zero raises

    cb = native.NativeCallback(raiser)
    m = mujoco.MjModel.from_xml_path(sys.argv[1])
    d = mujoco.MjData(m)
    lanes, W, X = np.zeros((1, 5), dtype=np.int64), np.zeros(4), np.zeros(5)
    clock = np.array([0, 1, 0, 0], dtype=np.int64)
    with cb.register(m, d, lanes, W, X, clock) as reg, cb.installed():
        mujoco.mj_step(m, d, 10)
        code, calls = reg.code(), reg.calls()
    print(json.dumps({"free": cb.loaded_without_numba, "code": code, "calls": calls, "ticks": int(clock[0])}))
""")


def test_a_step_loaded_without_numba_that_raises_is_still_recorded(tmp_path: Path, paper_xml: Path) -> None:
    script = tmp_path / "raiser.py"
    script.write_text(RAISER)
    runs = [subprocess.run([sys.executable, str(script), str(paper_xml)], capture_output=True, text=True,
                           timeout=600) for _ in range(2)]
    for r in runs:
        assert r.returncode == 0, r.stderr[-3000:]
    first, second = (json.loads(r.stdout.strip().splitlines()[-1]) for r in runs)
    from quad_mj.sim.native import STEP_RAISED

    assert second["free"]  # the second process loaded the object code
    for got in (first, second):
        assert got["code"] == STEP_RAISED and got["calls"] == 10 and got["ticks"] == 1
