"""The prebuilt closed loops (quad_mj.jit.PREBUILT, scripts/prebuild.py): they are those of these
sources; a fresh machine's first run of the paper loads them instead of compiling, without numba,
and flies the numbers a local compile flies; they are seeded only into the cache folder they were
built for, only where nothing can make numba's code differ, never over what is there, the index
entry last; and generic-CPU machine code is accepted on any CPU of its triple, nothing else is."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from conftest import cold_steps_cache

from quad_mj import jit
from quad_mj.sim import objcode

ROOT = Path(__file__).resolve().parents[2]
MANIFEST = json.loads((jit.PREBUILT / "MANIFEST.json").read_text())

pytestmark = pytest.mark.skipif(not jit.JIT or not sys.platform.startswith("linux"),
                                reason="the prebuilt closed loops are ELF objects loaded with numba on (Linux)")
usable = pytest.mark.skipif(Path(jit.active_dir()).name != MANIFEST["cache_folder"],
                            reason=f"built with numba {MANIFEST['numba']}: this numba's cache folder is another")

FLY = textwrap.dedent("""
    import json, sys
    import numpy as np
    import quad_mj
    r = quad_mj.run("paper", overrides={"sim.duration": 1.0})
    np.savez(sys.argv[1], **{k: np.asarray(v) for k, v in r.log.items()})
    print(json.dumps({"numba": "numba" in sys.modules, "verdict": r.metrics["verdict"]}))
""")


def _fly(tmp_path: Path, name: str, prebuilt: str) -> tuple[dict, str, dict[str, np.ndarray]]:
    """The paper's first second in another process, with the cache base folder ``tmp_path / name`` (empty
    unless the test filled it)."""
    out = tmp_path / f"{name}.npz"
    env = {**os.environ, "QUAD_MJ_CACHE_DIR": str(tmp_path / name), "QUAD_MJ_PREBUILT": prebuilt}
    r = subprocess.run([sys.executable, "-c", FLY, str(out)], capture_output=True, text=True, env=env, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    with np.load(out) as z:
        return json.loads(r.stdout.strip().splitlines()[-1]), r.stderr, {k: z[k] for k in z.files}


def test_the_prebuilt_files_are_those_of_these_sources() -> None:
    """A change to a source the cache key covers makes them stale: `python scripts/prebuild.py`."""
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "prebuild.py"), "--check"], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    for f in MANIFEST["files"]:
        assert (jit.PREBUILT / f).is_file(), f
    built = [json.loads((jit.PREBUILT / f).read_text())["host"] for f in MANIFEST["files"] if f.endswith(".json")]
    assert len(built) == 4 and all(h["cpu"] == objcode.PORTABLE_CPU for h in built)


@usable
def test_a_fresh_cache_folder_flies_the_paper_from_them_without_numba(tmp_path: Path) -> None:
    meta, err, log = _fly(tmp_path, "fresh", prebuilt="1")
    assert "compiling" not in err, err
    assert meta == {"numba": False, "verdict": "tracked"}
    steps = tmp_path / "fresh" / MANIFEST["cache_folder"] / "steps"
    assert {f for f in MANIFEST["files"]} <= {f.name for f in steps.iterdir()}
    assert log["t"].shape[0] == 1000


@usable
@pytest.mark.cold_cache
@pytest.mark.slow
def test_they_fly_the_numbers_of_a_local_compile(tmp_path: Path) -> None:
    """Bit for bit, the paper's first second: the generic CPU's code and this host's. The local flight's
    cache holds this session's compiled kernels but no step (conftest.cold_steps_cache): it compiles the
    paper's step and native callback for this host, not the kernels again (they test nothing here)."""
    pre, _, a = _fly(tmp_path, "prebuilt", prebuilt="1")
    cold_steps_cache(tmp_path / "local")
    local, _, b = _fly(tmp_path, "local", prebuilt="0")
    assert pre["numba"] is False and local["numba"] is True
    steps = tmp_path / "local" / MANIFEST["cache_folder"] / "steps"
    assert list(steps.glob("*.nbi"))  # it compiled here, for this host's CPU:
    assert {json.loads(f.read_text())["host"]["cpu"] for f in steps.glob("native-*.json")} == {objcode.host()["cpu"]}
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f"), k


# ---- seeding ---------------------------------------------------------------------------------------

def _fake(tmp_path: Path, folder: str, contents: dict[str, bytes], **extra: object) -> Path:
    """A prebuilt folder holding ``contents`` (name: bytes) for cache folder ``folder``, this Python, machine."""
    pre = tmp_path / "prebuilt"
    pre.mkdir(parents=True)
    for name, data in contents.items():
        (pre / name).write_bytes(data)
    man = {"cache_folder": folder, "python": "{}.{}".format(*sys.version_info[:2]), "platform": sys.platform,
           "machine": __import__("platform").machine(), "files": list(contents)}
    man.update(extra)
    (pre / "MANIFEST.json").write_text(json.dumps(man))
    return pre


FILES = {"step_a.compiled": b"1.0\n", "native-k.json": b"{}", "native-k.o": b"\x7fELF"}


@pytest.fixture
def seeding(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    for k in list(os.environ):
        if k.startswith("NUMBA_"):
            monkeypatch.delenv(k)
    monkeypatch.setenv("QUAD_MJ_PREBUILT", "1")
    monkeypatch.setattr(jit, "PREBUILT", _fake(tmp_path, "numba-0123", FILES))
    return tmp_path / "cache" / "numba-0123"


def test_seeding_copies_into_the_folder_it_was_built_for_the_index_entry_last(
        seeding: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    order: list[str] = []
    real = os.replace
    monkeypatch.setattr(jit.os, "replace", lambda a, b: (order.append(Path(b).name), real(a, b)))
    assert jit._seed(str(seeding)) == 3
    assert order == ["native-k.o", "native-k.json", "step_a.compiled"]
    assert {f.name: f.read_bytes() for f in (seeding / "steps").iterdir()} == FILES
    assert jit._seed(str(seeding)) == 0  # all there already


def test_seeding_never_overwrites_what_the_folder_has(seeding: Path) -> None:
    (seeding / "steps").mkdir(parents=True)
    (seeding / "steps" / "native-k.o").write_bytes(b"mine")
    assert jit._seed(str(seeding)) == 2
    assert (seeding / "steps" / "native-k.o").read_bytes() == b"mine"


@pytest.mark.parametrize("case", ["another folder", "NUMBA_OPT", "QUAD_MJ_PREBUILT=0", "another python",
                                  "a path in the manifest", "no manifest"])
def test_seeding_copies_nothing_where_the_files_may_not_fit(seeding: Path, monkeypatch: pytest.MonkeyPatch,
                                                            tmp_path: Path, case: str) -> None:
    target = str(seeding)
    if case == "another folder":
        target = str(seeding.with_name("numba-4567"))
    elif case == "NUMBA_OPT":
        monkeypatch.setenv("NUMBA_OPT", "0")  # (any NUMBA_* can change numba's code)
    elif case == "QUAD_MJ_PREBUILT=0":
        monkeypatch.setenv("QUAD_MJ_PREBUILT", "0")
    elif case == "another python":
        man = json.loads((jit.PREBUILT / "MANIFEST.json").read_text())
        (jit.PREBUILT / "MANIFEST.json").write_text(json.dumps({**man, "python": "2.7"}))
    elif case == "a path in the manifest":
        (tmp_path / "outside.o").write_bytes(b"x")
        monkeypatch.setattr(jit, "PREBUILT", _fake(tmp_path / "p2", "numba-0123", {}, files=["../outside.o"]))
    else:
        (jit.PREBUILT / "MANIFEST.json").unlink()
    assert jit._seed(target) == 0
    assert not Path(target, "steps").exists() or not any(Path(target, "steps").iterdir())


def test_a_folder_that_cannot_be_written_is_left_as_it_is(seeding: Path) -> None:
    seeding.parent.mkdir(parents=True)
    seeding.write_text("a file where the folder would be")  # (root can write anywhere: this cannot be made)
    assert jit._seed(str(seeding)) == 0


# ---- which machine code may run here --------------------------------------------------------------

def test_generic_cpu_code_of_this_triple_runs_here_and_nothing_else_does(monkeypatch: pytest.MonkeyPatch) -> None:
    for k in list(os.environ):
        if k.startswith("NUMBA_"):
            monkeypatch.delenv(k)
    here = objcode.host()
    generic = {**here, "cpu": objcode.PORTABLE_CPU, "features": "", "env": {"NUMBA_CPU_NAME": "generic"}}
    assert objcode.host_matches(here)
    assert objcode.host_matches(generic)
    assert not objcode.host_matches({**generic, "triple": "aarch64-unknown-linux-gnu"})
    assert not objcode.host_matches({**generic, "env": {"NUMBA_CPU_NAME": "generic", "NUMBA_OPT": "0"}})
    assert not objcode.host_matches({**generic, "env": []})
    assert not objcode.host_matches({**here, "cpu": "some-other-cpu"})
    assert not objcode.host_matches(None)
    monkeypatch.setenv("NUMBA_OPT", "0")  # this process compiles differently: only its own code fits
    assert not objcode.host_matches(generic)
    monkeypatch.delenv("NUMBA_OPT")
    monkeypatch.setenv("NUMBA_CPU_NAME", "skylake")  # it asks for code for a CPU: generic code is not that
    assert not objcode.host_matches(generic)
    monkeypatch.setenv("NUMBA_CPU_NAME", "generic")  # ... unless it asks for the generic CPU's
    assert objcode.host_matches(generic)
