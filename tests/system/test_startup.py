"""Start-up: a run compiles only what it uses, says so the first time, and the light paths stay light.

* the generated step names only the run's controller kernels and the effects that are on
  (quad_mj.sim.stepgen), and its name (the cache key) changes with any of them;
* the first run of a step announces the compile (quad_mj.notices) and enters it in the
  cache folder's index; later ones load it silently;
* ``quad-mj warmup`` compiles what configs need; a read-only warm cache runs;
* ``quad-mj --help`` and argument errors import neither numpy, MuJoCo nor numba.
"""

from __future__ import annotations

import json
import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from quad_mj import notices
from quad_mj.config import load_config
from quad_mj.controllers.ticks import BUILTIN
from quad_mj.jit import JIT, active_dir
from quad_mj.sim import stepgen
from quad_mj.sim.simulation import Simulation

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("numpy", "mujoco", "numba")


def _modules_after(argv: list[str]) -> tuple[int, list[str]]:
    code = ("import sys, json\nfrom quad_mj.apps.cli import main\n"
            f"try:\n    rc = main({argv!r})\nexcept SystemExit as e:\n    rc = e.code\n"
            f"print(json.dumps([rc, [m for m in {HEAVY!r} if m in sys.modules]]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    rc, mods = json.loads(out.stdout.strip().splitlines()[-1])
    return rc, mods


@pytest.mark.parametrize("argv", [["--help"], ["run", "--help"], ["warmup", "--help"], ["run", "--bogus"],
                                  ["nosuchcommand"], []])
def test_help_and_argument_errors_import_no_numpy_mujoco_or_numba(argv: list[str]) -> None:
    rc, mods = _modules_after(argv)
    assert rc in (0, 2)
    assert mods == [], f"quad-mj {' '.join(argv)} imported {mods}"


# modules a warm flight of the paper (no wind, no sensors, no CI report, one process) never uses: each
# was 10-65 ms of every `quad-mj run` or one-worker sweep (numba: the whole compiler)
UNUSED_WHEN_WARM = ("numba", "numpy.random", "concurrent.futures", "multiprocessing", "xml.etree.ElementTree",
                    "matplotlib", "quad_mj.firmware.build")


def _modules_of_a_warm(argv: list[str], tmp_path: Path) -> list[str]:
    code = ("import sys, json\nfrom quad_mj.apps.cli import main\n"
            f"rc = main({argv!r})\n"
            f"print(json.dumps([rc, [m for m in {UNUSED_WHEN_WARM!r} if m in sys.modules]]))")
    for _ in range(2):  # the first may compile (a fresh cache folder); the second is a warm one
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, check=True,
                             cwd=tmp_path)
        shutil.rmtree(tmp_path / "out", ignore_errors=True)
    rc, mods = json.loads(out.stdout.strip().splitlines()[-1])
    assert rc == 0, out.stdout + out.stderr
    return mods


@pytest.mark.skipif(not JIT, reason="the light path is the compiled one")
@pytest.mark.parametrize("argv", [["run", "--set", "sim.duration=0.5", "--out", "out", "--quiet"],
                                  ["sweep", "SWEEP", "--out", "out", "--quiet", "--workers", "1"]])
def test_a_warm_run_and_a_one_worker_sweep_import_nothing_they_do_not_use(argv: list[str], tmp_path: Path) -> None:
    (tmp_path / "two.yaml").write_text("base: paper\nset: {sim.duration: 0.5}\ngrid: {disturbance.scale: [0.5, 1.0]}\n")
    argv = [str(tmp_path / "two.yaml") if a == "SWEEP" else a for a in argv]
    assert _modules_of_a_warm(argv, tmp_path) == []


_ATEXIT_CONTROLLER = """
import atexit, os
from quad_mj.controllers.base import register
from quad_mj.controllers.pid import PID
atexit.register(lambda: open(os.environ["QUAD_MJ_TEST_MARK"], "w").write("ran"))

@register("pid_atexit")
class PIDAtExit(PID):
    pass
"""


def test_a_command_ends_its_process_without_the_teardown_but_runs_the_exit_handlers(tmp_path: Path) -> None:
    """`quad-mj` ends its process with os._exit once the command is done (the interpreter's teardown
    was a sixth of a warm run): a user's atexit handler still runs, every line of output arrives,
    and the exit code is the command's."""
    (tmp_path / "atexit_ctrl.py").write_text(_ATEXIT_CONTROLLER)
    mark = tmp_path / "mark"
    cmd = [sys.executable, "-m", "quad_mj.apps.cli", "run", "--quiet", "--out", str(tmp_path / "out"),
           "--set", f"controller.module={tmp_path / 'atexit_ctrl.py'}", "--set", "controller.name=pid_atexit",
           "--set", "sim.duration=0.2"]
    env = {**os.environ, "QUAD_MJ_TEST_MARK": str(mark)}
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert mark.read_text() == "ran"
    assert r.stdout.rstrip().splitlines()[-1].startswith(f"wrote {tmp_path / 'out'}/")
    mark.unlink()
    r = subprocess.run([*cmd[:6], str(tmp_path / "out2"), *cmd[7:], "--check", "rmse_z < 0 cm"], capture_output=True,
                       text=True, timeout=600, env=env, cwd=tmp_path)
    assert r.returncode == 1, r.stdout + r.stderr  # a failed check: the command's code, through os._exit
    assert mark.read_text() == "ran"


# ----------------------------------------------------------------------------------- what is compiled
def _source(kernels: list, drag: bool, sensors: bool) -> str:
    name = stepgen.variant(kernels, drag, sensors)
    kinds, user = stepgen._split(kernels)
    got_name, src = stepgen._source(kinds, user, drag, sensors)
    assert got_name == name
    return src


def test_the_generated_step_names_only_the_runs_controllers_and_effects() -> None:
    cascade, pid, se3 = BUILTIN
    src = _source([pid, pid], drag=False, sensors=False)
    assert "import pid_step as _kind1" in src and "cascade_tick" not in src and "se3_step" not in src
    assert "no_loads as effects_loads" in src and "no_sense as effects_sense" in src
    assert "import effects_loads" not in src
    src = _source([cascade, se3], drag=True, sensors=False)
    assert "_kind0(" in src and "_kind2(" in src and "pid_step" not in src
    assert "from quad_mj.sim.effects import effects_loads" in src and "no_sense as effects_sense" in src
    src = _source([], drag=False, sensors=True)  # Python controllers only
    assert "_kind" not in src and "effects_sense, effects_unsense" in src


def test_every_combination_has_its_own_step_name_and_repeats_or_order_do_not_matter() -> None:
    cascade, pid, se3 = BUILTIN
    names = {stepgen.variant(k, d, s) for k in ([cascade], [pid], [se3], [cascade, pid, se3], [])
             for d in (False, True) for s in (False, True)}
    assert len(names) == 20
    assert stepgen.variant([se3, cascade, se3], True, False) == stepgen.variant([cascade, se3], True, False)


def test_a_run_uses_the_step_of_its_controller_and_effects() -> None:
    sim = Simulation(load_config(None, ["controller.name=pid", "sim.duration=0.01"]))
    mod = sim._step_mod
    assert (mod.kinds, mod.drag, mod.sensors) == ([1], False, False)
    sim = Simulation(load_config(None, ["sim.duration=0.01", "drag.body=true", "sensors.preset=mocap"]))
    mod = sim._step_mod
    assert (mod.kinds, mod.drag, mod.sensors) == ([0], True, True)
    assert mod.name == stepgen.variant([BUILTIN[0]], True, True)


# ----------------------------------------------------------------------------------- the first-run notice
def test_a_first_run_announces_its_compile_once_and_enters_it_in_the_index(tmp_path: Path,
                                                                           monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(stepgen, "_index", lambda name: tmp_path / f"{name}.compiled")  # an empty index
    heard: list[str] = []
    sim = Simulation(load_config(None, ["sim.duration=0.01"]))
    with notices.listen(heard.append):
        assert sim.needs_compile == JIT
        sim.run()
        again = Simulation(load_config(None, ["sim.duration=0.01"]))
        assert not again.needs_compile
        again.run()
    if JIT:
        assert len(heard) == 1 and heard[0].startswith("compiling the closed loop for gftsm_rbf (first run")
        assert (tmp_path / f"{sim._step_mod.name}.compiled").exists()
    else:
        assert heard == []


def test_the_progress_eta_ignores_the_first_chunk() -> None:
    from quad_mj.apps.common import Progress

    bar = Progress("x", enabled=True)
    bar.t0 -= 60.0  # a first chunk that took a minute (compiling)
    import io

    err = io.StringIO()
    real, sys.stderr = sys.stderr, err
    try:
        bar(0.1)
        bar(0.2)
    finally:
        sys.stderr = real
    first, second = err.getvalue().split("\r")[1:]
    assert first.endswith("eta  ...")
    assert float(second.split("eta")[1].strip().rstrip("s")) < 10.0  # not 540 s extrapolated from the compile


# ----------------------------------------------------------------------------------- warmup
def test_warmup_names_the_steps_of_a_config_and_of_a_sweep() -> None:
    from quad_mj.warmup import all_steps, steps_of, warm

    steps = steps_of("paper")
    assert len(steps) == 1 and steps[0].cfgs[0].controller.name == "gftsm_rbf"
    sweep = steps_of(str(ROOT / "configs" / "sweeps" / "robustness.yaml"))
    assert len(sweep) > 1
    every = all_steps()
    lines: list[str] = []
    warm(every[:0], report=lines.append)
    assert len(every) == 16
    names = set()
    for s in every:
        from quad_mj.warmup import _runner

        names.add(_runner(s)._step_mod.name)
    assert len(names) == 16


def test_warmup_of_a_cached_config_compiles_nothing() -> None:
    from quad_mj.warmup import steps_of, warm

    sim = Simulation(load_config(None, ["sim.duration=0.01"]))
    sim.compile()  # (cached by now, or compiled here)
    lines: list[str] = []
    n, cached, _ = warm(steps_of("paper"), report=lines.append)
    if JIT:
        assert (n, cached) == (0, 1) and "1 cached already" in lines[0]


def test_warmup_refuses_a_bad_config_in_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("sim:\n  duration: -1\n")
    out = subprocess.run([sys.executable, "-m", "quad_mj.apps.cli", "warmup", str(bad)], capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 2
    assert out.stderr.startswith("quad-mj: error:") and "sim.duration" in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1


# ----------------------------------------------------------------------------------- read-only warm cache
# root writes through a read-only mode: as root, the flight's process also refuses itself every write
# under the folder (what a read-only mount does: EACCES / EROFS)
_READ_ONLY = """
import builtins, errno, io, os
RO = os.path.realpath(os.environ["QUAD_MJ_CACHE_DIR"])
def _ro(path):
    try:
        return os.path.realpath(os.fspath(path)).startswith(RO)
    except TypeError:
        return False
def _refuse(path):
    raise PermissionError(errno.EROFS, "Read-only file system", os.fspath(path))
_open, _osopen, _replace, _mkdir = builtins.open, os.open, os.replace, os.mkdir
def open_(file, mode="r", *a, **k):
    if any(c in mode for c in "wax+") and _ro(file):
        _refuse(file)
    return _open(file, mode, *a, **k)
def osopen(path, flags, *a, **k):
    if flags & (os.O_WRONLY | os.O_RDWR | os.O_CREAT) and _ro(path):
        _refuse(path)
    return _osopen(path, flags, *a, **k)
def replace(src, dst, *a, **k):
    if _ro(dst):
        _refuse(dst)
    return _replace(src, dst, *a, **k)
def mkdir(path, *a, **k):
    if _ro(path):
        _refuse(path)
    return _mkdir(path, *a, **k)
builtins.open = io.open = open_
os.open, os.replace, os.mkdir = osopen, replace, mkdir
"""


def _run_read_only(base: Path, folder: Path, body: str, cwd: Path) -> subprocess.CompletedProcess:
    """Run ``body`` in a fresh Python with QUAD_MJ_CACHE_DIR=base, ``folder`` (and all in it) read-only."""
    every = [folder, *folder.rglob("*")]
    for p in every:
        os.chmod(p, (0o555 if p.is_dir() else 0o444))
    env = {**os.environ, "QUAD_MJ_CACHE_DIR": str(base)}
    try:
        return subprocess.run([sys.executable, "-c", (_READ_ONLY if os.geteuid() == 0 else "") + body],
                              capture_output=True, text=True, timeout=600, env=env, cwd=cwd)
    finally:
        for p in every:
            os.chmod(p, stat.S_IRWXU)  # (so that pytest can remove it)


@pytest.mark.skipif(not JIT, reason="numba off: nothing is cached")
def test_a_read_only_warm_cache_runs_without_compiling_or_writing(tmp_path: Path) -> None:
    Simulation(load_config(None, ["sim.duration=0.01"])).compile()  # the paper step is in this process's cache
    base = tmp_path / "ro"
    warm = base / Path(active_dir()).name
    shutil.copytree(active_dir(), warm)
    before = sorted((str(p), p.stat().st_mtime_ns) for p in warm.rglob("*"))
    out = _run_read_only(base, warm, "import quad_mj, sys\nfrom quad_mj import jit, notices\n"
                         "heard = []\nwith notices.listen(heard.append):\n"
                         "    r = quad_mj.run('paper', overrides={'sim.duration': 0.2})\n"
                         "print(r.status, jit.READ_ONLY_MISSES, heard)", tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "completed [] []", out.stdout + out.stderr[-2000:]
    assert sorted((str(p), p.stat().st_mtime_ns) for p in warm.rglob("*")) == before


@pytest.mark.skipif(not JIT, reason="numba off: nothing is cached")
@pytest.mark.cold_cache
def test_a_read_only_cache_without_the_step_compiles_in_memory_and_writes_nothing(tmp_path: Path) -> None:
    base = tmp_path / "ro"
    empty = base / Path(active_dir()).name
    empty.mkdir(parents=True)
    out = _run_read_only(base, empty, "from quad_mj import jit\nfrom quad_mj.controllers.sliding import sig\n"
                         "print(sig(2.0, 0.5), bool(jit.READ_ONLY_MISSES))", tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split()[-1] == "True"  # compiled, not kept
    assert list(empty.rglob("*")) == []
    assert not list((ROOT / "controllers" / "__pycache__").glob("sliding.sig-*.nbi"))  # nor beside the sources


def test_the_modules_left_out_of_the_cache_key_hold_no_kernel() -> None:
    """quad_mj.jit leaves them out of the folder's hash: a kernel in them would not invalidate it."""
    from quad_mj import jit

    for name in jit._NEVER_COMPILED:
        path = ROOT / "src" / "quad_mj" / name
        path = path if path.exists() else ROOT / name  # apps/, models/, configs/: their own folders here
        assert path.exists(), name
        for f in sorted(path.rglob("*.py")) if path.is_dir() else [path]:
            text = f.read_text()
            assert "njit" not in text and "import numba" not in text, f
