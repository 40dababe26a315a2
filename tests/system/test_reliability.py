"""Reliability: nothing lost, nothing hangs, every bad value refused (issue 9's failures 1-9).

Each test is named for the guarantee it checks; docs/cli.md's "Guarantees" section lists them.
Tests that need real processes (parallel runs, killed sweeps, the viewer's startup) start
``quad-mj`` as a subprocess; the others call the CLI's ``main`` in this process.
"""

from __future__ import annotations

import csv
import datetime as dt
import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from quad_mj.analysis.results import load_log
from quad_mj.apps.cli import main
from quad_mj.config import load_config
from quad_mj.errors import ConfigError, QuadMjError
from quad_mj.sim.simulation import Simulation

QUAD_MJ = str(Path(sys.executable).parent / "quad-mj")
RUN_FILES = {"log.npz", "metrics.json", "config.yaml"}


def _cli(capsys, *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def _one_error_line(err: str, *needles: str) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("quad-mj: error: "), err
    for n in needles:
        assert n in lines[0], (n, lines[0])


def _sweep_file(path: Path, duration: float = 0.3, scales: tuple[float, ...] = (0.5, 1.0)) -> Path:
    path.write_text(f"set:\n  sim.duration: {duration}\ngrid:\n  disturbance.scale: {list(scales)}\n")
    return path


# ---------------------------------------------------------------------------- 1. run folders
def test_runs_started_in_the_same_second_keep_every_folder(tmp_path, monkeypatch, capsys):
    """The default folder's name is taken (as by a run started in the same second): the run
    moves its results to the next free name and leaves the other folder as it was."""
    monkeypatch.chdir(tmp_path)
    now = dt.datetime.now()
    taken = []
    for s in range(0, 40):  # every name the run could pick in the next 40 s
        stamp = (now + dt.timedelta(seconds=s)).strftime("%Y%m%d-%H%M%S")
        d = tmp_path / "runs" / f"{stamp}-gftsm_rbf"
        d.mkdir(parents=True)
        (d / "other.txt").write_text("another run's results\n")
        taken.append(d)
    rc, out, _ = _cli(capsys, "run", "--quiet", "--set", "sim.duration=0.2")
    assert rc == 0
    new = [p for p in (tmp_path / "runs").iterdir() if p not in taken]
    assert len(new) == 1 and new[0].name.endswith("-gftsm_rbf-2")
    assert {p.name for p in new[0].iterdir()} == RUN_FILES
    assert f"wrote {Path('runs') / new[0].name}/" in out
    for d in taken:
        assert [p.name for p in d.iterdir()] == ["other.txt"]


@pytest.mark.slow
def test_eight_parallel_runs_keep_eight_complete_folders(tmp_path):
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    procs = [subprocess.Popen([QUAD_MJ, "run", "--quiet", "--set", f"sim.duration={0.2 + 0.01 * i}"], cwd=tmp_path,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env) for i in range(8)]
    results = [p.communicate(timeout=600) for p in procs]
    assert [p.returncode for p in procs] == [0] * 8, [r[1].decode()[-300:] for r in results]
    folders = sorted((tmp_path / "runs").iterdir())
    assert len(folders) == 8, folders
    durations = set()
    for f in folders:
        assert {p.name for p in f.iterdir()} == RUN_FILES, f
        durations.add(load_config(f / "config.yaml").sim.duration)
    assert durations == {0.2 + 0.01 * i for i in range(8)}  # each run's own results, none merged


def test_an_out_in_use_is_refused_before_simulating(tmp_path, monkeypatch, capsys):
    from quad_mj.analysis.results import RunFolder

    monkeypatch.chdir(tmp_path)
    holder = RunFolder("res", "gftsm_rbf")  # as a run simulating into --out res holds it
    try:
        calls: list = []
        with monkeypatch.context() as m:
            m.setattr("quad_mj.api._simulate", lambda *a: calls.append(a))
            rc, _, err = _cli(capsys, "run", "--out", "res")
        assert rc == 2 and not calls
        _one_error_line(err, "--out res: another quad-mj command is writing into this folder")
    finally:
        holder.abort()
    rc, _, _ = _cli(capsys, "run", "--quiet", "--set", "sim.duration=0.2", "--out", "res")
    assert rc == 0 and {p.name for p in (tmp_path / "res").iterdir()} == RUN_FILES


def test_run_overwrite_replaces_a_run_folder_and_only_a_run_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    fast = ("--quiet", "--set", "sim.duration=0.2")
    assert _cli(capsys, "run", *fast, "--out", "res")[0] == 0
    (tmp_path / "res" / "note.txt").write_text("old")
    rc, _, err = _cli(capsys, "run", *fast, "--out", "res")
    assert rc == 2
    _one_error_line(err, "--out res: folder exists and is not empty (--overwrite replaces a run folder)")
    rc, _, _ = _cli(capsys, "run", *fast, "--set", "sim.seed=7", "--out", "res", "--overwrite")
    assert rc == 0 and {p.name for p in (tmp_path / "res").iterdir()} == RUN_FILES
    assert "seed: 7" in (tmp_path / "res" / "config.yaml").read_text()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no staging or old copy left
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "thesis.tex").write_text("years of work")
    rc, _, err = _cli(capsys, "run", *fast, "--out", "mine", "--overwrite")
    assert rc == 2
    _one_error_line(err, "--out mine: --overwrite replaces only a quad-mj run folder (one with config.yaml or "
                         "report.md); this one has neither")
    assert [p.name for p in (tmp_path / "mine").iterdir()] == ["thesis.tex"]


def test_a_full_disk_names_the_file_it_could_not_write(tmp_path, monkeypatch, capsys):
    import errno

    monkeypatch.chdir(tmp_path)

    def full(fd: int) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")  # as a write or fsync on a full disk: no filename

    monkeypatch.setattr("quad_mj.analysis.results.os.fsync", full)
    rc, _, err = _cli(capsys, "run", "--quiet", "--set", "sim.duration=0.2", "--out", "res")
    assert rc == 2
    _one_error_line(err, "log.npz: No space left on device")
    assert str(tmp_path) in err or ".res.staging" in err
    assert not (tmp_path / "res").exists() or not any((tmp_path / "res").iterdir())


def test_the_final_move_never_merges_into_a_folder_filled_meanwhile(tmp_path, monkeypatch, capsys):
    """Something writes into the (empty) --out while the run simulates: its files stay, and the
    results go to a free sibling name instead."""
    monkeypatch.chdir(tmp_path)
    from quad_mj import api

    real = api._simulate

    def simulate_then_intrude(*a):
        res = real(*a)
        (tmp_path / "res").mkdir()
        (tmp_path / "res" / "mine.txt").write_text("x")
        return res

    monkeypatch.setattr(api, "_simulate", simulate_then_intrude)
    rc, out, _ = _cli(capsys, "run", "--quiet", "--set", "sim.duration=0.2", "--out", "res")
    assert rc == 0
    assert [p.name for p in (tmp_path / "res").iterdir()] == ["mine.txt"]
    assert {p.name for p in (tmp_path / "res-2").iterdir()} == RUN_FILES and "wrote res-2/" in out


# ---------------------------------------------------------------------------- 2. sweeps and their spec
def test_resume_with_another_spec_is_refused_naming_the_key(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    sw = _sweep_file(tmp_path / "s.yaml", duration=0.3)
    assert _cli(capsys, "sweep", "s.yaml", "--out", "o", "--workers", "1", "--quiet")[0] == 0
    spec_before = (tmp_path / "o" / "sweep.yaml").read_text()
    assert "# spec sha256: " in spec_before
    _sweep_file(sw, duration=0.2)
    rc, _, err = _cli(capsys, "sweep", "s.yaml", "--out", "o", "--resume", "--workers", "1", "--quiet")
    assert rc == 2
    _one_error_line(err, "set.sim.duration", "0.2", "0.3", "--force")
    assert (tmp_path / "o" / "sweep.yaml").read_text() == spec_before  # the folder's spec is not lost
    rc, _, _ = _cli(capsys, "sweep", "s.yaml", "--out", "o", "--resume", "--force", "--workers", "1", "--quiet")
    assert rc == 0
    kept = [p for p in (tmp_path / "o").glob("sweep.*.yaml")]
    assert len(kept) == 1 and kept[0].read_text() == spec_before


def test_resume_drops_duplicate_rows(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    _sweep_file(tmp_path / "s.yaml")
    assert _cli(capsys, "sweep", "s.yaml", "--out", "o", "--workers", "1", "--quiet")[0] == 0
    results = tmp_path / "o" / "results.csv"
    lines = results.read_text().splitlines(keepends=True)
    results.write_text("".join(lines + lines[1:]))  # every row twice
    assert _cli(capsys, "sweep", "s.yaml", "--out", "o", "--resume", "--workers", "1", "--quiet")[0] == 0
    assert results.read_text().splitlines(keepends=True) == lines


def test_a_run_folder_s_config_flies_again_from_another_directory(tmp_path, monkeypatch, capsys):
    """A model given relative to the working directory is saved as an absolute path, so the run's
    config.yaml reproduces the run from anywhere (the same log, bit for bit)."""
    import shutil

    from quad_mj.paths import models_dir

    work = tmp_path / "work"
    shutil.copytree(models_dir() / "paper_quad", work / "quads" / "paper_quad")
    monkeypatch.chdir(work)
    rc, _, _ = _cli(capsys, "run", "--model", "quads/paper_quad/scene.xml", "--set", "sim.duration=0.2",
                    "--out", "a", "--quiet")
    assert rc == 0
    saved = load_config(work / "a" / "config.yaml")
    assert saved.model.path == str(work / "quads" / "paper_quad" / "scene.xml")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    rc, _, _ = _cli(capsys, "run", str(work / "a" / "config.yaml"), "--out", "b", "--quiet")
    assert rc == 0
    assert np.array_equal(load_log(work / "a")["pos"], load_log(elsewhere / "b")["pos"])


# ---------------------------------------------------------------------------- 3. killed sweeps
def _descendants(pid: int) -> set[int]:
    out, todo = set(), [pid]
    while todo:
        p = todo.pop()
        try:
            kids = Path(f"/proc/{p}/task/{p}/children").read_text().split()
        except OSError:
            kids = []
        for k in map(int, kids):
            if k not in out:
                out.add(k)
                todo.append(k)
    return out


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


#: the sweep command run from a process with another thread: its workers then come from a forkserver
_THREADED = """
import sys, threading, time
threading.Thread(target=time.sleep, args=(3600,), daemon=True).start()
from quad_mj.apps.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize(("sig", "start"), [(signal.SIGKILL, "fork"), (signal.SIGTERM, "fork"),
                                            (signal.SIGKILL, "forkserver")],
                         ids=["SIGKILL", "SIGTERM", "SIGKILL-forkserver"])
def test_a_killed_sweep_leaves_no_process(tmp_path, sig, start):
    """Kill the sweep's main process while its two workers fly: the workers (forked from it, or from
    a forkserver when the process runs another thread), the forkserver and the resource tracker all
    end, and a caller's communicate() returns (nothing holds the pipes)."""
    _sweep_file(tmp_path / "s.yaml", duration=20.0, scales=tuple(0.5 + 0.05 * i for i in range(40)))
    cmd = [QUAD_MJ] if start == "fork" else [sys.executable, "-c", _THREADED]
    p = subprocess.Popen([*cmd, "sweep", "s.yaml", "--out", "o", "--workers", "2", "--quiet"], cwd=tmp_path,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    results = tmp_path / "o" / "results.csv"
    t0 = time.monotonic()
    while time.monotonic() - t0 < 300 and p.poll() is None:
        if results.is_file() and len(results.read_text().splitlines()) >= 2:  # the workers are flying
            break
        time.sleep(0.1)
    helpers = _descendants(p.pid)
    least = 2 if start == "fork" else 3  # 2 workers (and the forkserver, and the tracker)
    assert p.poll() is None and len(helpers) >= least, helpers
    os.kill(p.pid, sig)
    try:
        _, err = p.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        p.kill()
        pytest.fail("communicate() hung: something still holds the sweep's stdout/stderr")
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(_alive(h) for h in helpers):
        time.sleep(0.1)
    left = [h for h in helpers if _alive(h)]
    for h in left:
        os.kill(h, signal.SIGKILL)
    assert not left, left
    if sig == signal.SIGTERM:
        assert p.returncode == 143
        lines = err.decode().strip().splitlines()
        assert len(lines) == 1 and lines[0] == "quad-mj: terminated (SIGTERM): the finished runs are in " \
            "o/results.csv: continue with --resume", lines
    else:
        assert p.returncode == -9


def _pool_helpers_of(pid: int) -> list[int]:
    """Live processes started for the pool of the sweep process ``pid`` (their lifeline names it)."""
    from quad_mj._lifeline import ENV

    mark = f"{ENV}={pid}".encode()
    found = []
    for env in Path("/proc").glob("[0-9]*/environ"):
        try:
            if mark in env.read_bytes().split(b"\0") and _alive(int(env.parent.name)):
                found.append(int(env.parent.name))
        except OSError:
            pass
    return found


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_a_refused_sweep_leaves_no_forkserver(tmp_path):
    """The sweep command starts its forkserver before it reads the sweep file (so that the two
    import quad-mj side by side); a file it refuses still ends with exit 2, one error line,
    pipes closed at once, and no forkserver left behind."""
    (tmp_path / "s.yaml").write_text("grid:\n  disturbance.scael: [1, 2]\n")
    p = subprocess.Popen([QUAD_MJ, "sweep", "s.yaml", "--out", "o", "--workers", "2", "--quiet"], cwd=tmp_path,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        _, err = p.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        p.kill()
        pytest.fail("communicate() hung: something still holds the sweep's stdout/stderr")
    assert p.returncode == 2
    _one_error_line(err.decode(), "disturbance.scael")
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and _pool_helpers_of(p.pid):
        time.sleep(0.1)
    left = _pool_helpers_of(p.pid)
    for h in left:
        os.kill(h, signal.SIGKILL)
    assert not left, left
    assert not (tmp_path / "o").exists()


# ---------------------------------------------------------------------------- 4. non-finite values, divergence
@pytest.mark.parametrize("setting", ["disturbance.scale=.inf", "sim.initial_yaw=.nan", "controller.position.eta=.inf",
                                     "controller.position.lam=.inf", "controller.rbf.sigma=.inf"])
def test_non_finite_values_are_refused_naming_the_key(tmp_path, monkeypatch, capsys, setting):
    monkeypatch.chdir(tmp_path)
    rc, _, err = _cli(capsys, "run", "--set", setting, "--out", "o")
    key = setting.split("=")[0]
    assert rc == 2
    _one_error_line(err, f"--set: {key}: must be finite")
    assert not (tmp_path / "o").exists()


def test_a_divergence_names_the_first_bad_quantity_and_its_time(tmp_path, monkeypatch, capfd):
    """A disturbance of 1e300 (finite, absurd): MuJoCo rejects the first acceleration. The status
    says so at t = 0, nothing is printed and no MUJOCO_LOG.TXT is written, the log holds only
    what happened before, and two identical runs give identical logs (no uninitialised memory)."""
    monkeypatch.chdir(tmp_path)
    cfg = load_config(overrides=["disturbance.scale=1e300", "sim.duration=3"])
    logs = [Simulation(cfg).run() for _ in range(2)]
    status = logs[0]["status"]
    assert status.startswith("diverged at t=0.0000 s: MuJoCo: Nan, Inf or huge value in QACC"), status
    assert "1 MuJoCo warning" in status
    out, err = capfd.readouterr()
    assert "WARNING" not in out + err and not (tmp_path / "MUJOCO_LOG.TXT").exists()
    for k in ("t", "pos", "pos_ref", "vel_ref", "att_ref", "thrust"):
        np.testing.assert_array_equal(logs[0][k], logs[1][k])
        assert np.all(np.isfinite(logs[0][k]))
    assert len(logs[0]["t"]) == 1 and logs[0]["t"][-1] <= 0.0


def test_a_batched_divergence_reports_the_solo_time(tmp_path):
    """In a batched sweep group a MuJoCo reset would move every vehicle: the group flies one by
    one instead, so the diverged run reports the same time as alone (inside the run)."""
    from quad_mj.studies.sweeps import expand, parse_sweep, run_group, run_one

    spec = parse_sweep({"set": {"sim.duration": 3.0}, "grid": {"disturbance.scale": [1.0, 1e300, 2.0]}})
    runs = expand(spec)
    grouped = run_group(runs)
    solo = [run_one(r) for r in runs]
    assert [r["status"] for r in grouped] == ["completed", "diverged", "completed"]
    assert [r["message"] for r in grouped] == [r["message"] for r in solo]
    assert grouped[1]["message"].startswith("diverged at t=0.0000 s")


# ---------------------------------------------------------------------------- 5. one line, exit 2, nothing written
@pytest.mark.parametrize("setting", ["sim.duration=.inf", "sim.physics_hz=.inf", "events.mass_drop.time=.inf",
                                     "sim.initial_yaw=.inf", f"sim.log_every={10**21}", "sim.duration=1.0e+12",
                                     "sim.physics_hz=1.0e+7", "sim.physics_hz=1000000"])
def test_absurd_values_are_one_line_exit_2(tmp_path, monkeypatch, capsys, setting):
    monkeypatch.chdir(tmp_path)
    extra = ["--set", "sim.duration=2000"] if setting == "sim.physics_hz=1000000" else []  # 2e9 steps
    rc, _, err = _cli(capsys, "run", *extra, "--set", setting, "--out", "o")
    assert rc == 2
    _one_error_line(err)
    assert not any(tmp_path.iterdir())


def test_the_memory_a_run_needs_is_checked_before_allocating(monkeypatch):
    from quad_mj.sim import logbuf, simulation

    monkeypatch.setattr(logbuf, "available_memory", lambda: 10 * 2**20)  # 10 MiB free (check_memory's look-up)
    with pytest.raises(ConfigError, match=r"sim\.duration: the log \(20001 samples x 35 columns\) needs about "
                                          r"0\.0209 GiB, more than the 0\.00977 GiB available"):
        Simulation(load_config())
    assert simulation.available_memory() is not None or not Path("/proc/meminfo").exists()


def test_a_binary_config_file_is_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bin.yaml").write_bytes(bytes(range(256)))
    rc, _, err = _cli(capsys, "run", "bin.yaml", "--out", "o")
    assert rc == 2
    _one_error_line(err, "bin.yaml: not a text file")


@pytest.mark.parametrize("out, message", [("/proc/x", "cannot create a folder in /proc"),
                                          ("/dev/null/x", "/dev/null is not a folder"),
                                          ("afile", "exists and is not a folder"),
                                          ("", "--out: empty path")])
@pytest.mark.parametrize("cmd", ["run", "compare", "sweep"])
def test_every_bad_out_is_one_line_before_simulating(tmp_path, monkeypatch, capsys, out, message, cmd):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("x")
    _sweep_file(tmp_path / "s.yaml")
    calls = []
    monkeypatch.setattr("quad_mj.api._simulate", lambda *a: calls.append(a))
    argv = ["sweep", "s.yaml", "--workers", "1"] if cmd == "sweep" else [cmd]
    rc, _, err = _cli(capsys, *argv, "--out", out)
    assert rc == 2 and not calls
    _one_error_line(err, message)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile", "s.yaml"]


def test_resume_over_a_binary_results_file_is_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    _sweep_file(tmp_path / "s.yaml")
    (tmp_path / "o").mkdir()
    (tmp_path / "o" / "results.csv").write_bytes(bytes(range(256)) * 4)
    rc, _, err = _cli(capsys, "sweep", "s.yaml", "--out", "o", "--resume", "--workers", "1")
    assert rc == 2
    _one_error_line(err, "o/results.csv: not a results file")


def test_resume_over_one_line_of_text_is_refused_and_the_file_kept(tmp_path, monkeypatch, capsys):
    # one line without a newline read as a torn header: the file was silently replaced
    monkeypatch.chdir(tmp_path)
    _sweep_file(tmp_path / "s.yaml")
    (tmp_path / "o").mkdir()
    mine = b"my notes about this sweep, 40 bytes long"
    (tmp_path / "o" / "results.csv").write_bytes(mine)
    rc, _, err = _cli(capsys, "sweep", "s.yaml", "--out", "o", "--resume", "--workers", "1")
    assert rc == 2
    _one_error_line(err, "o/results.csv: not a results file")
    assert (tmp_path / "o" / "results.csv").read_bytes() == mine
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["results.csv"]


def test_resume_over_a_torn_header_starts_again(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    _sweep_file(tmp_path / "s.yaml")
    (tmp_path / "o").mkdir()
    (tmp_path / "o" / "results.csv").write_text("run_id,disturbance.sc")  # killed while writing its header
    rc, _, _ = _cli(capsys, "sweep", "s.yaml", "--out", "o", "--resume", "--workers", "1")
    assert rc == 0 and len((tmp_path / "o" / "results.csv").read_text().splitlines()) == 3


@pytest.mark.parametrize("value", [".nan", ".inf"])
def test_a_sweep_grid_with_non_finite_values_is_refused_before_the_first_run(tmp_path, monkeypatch, capsys, value):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.yaml").write_text(f"grid:\n  disturbance.scale: [1.0, {value}]\n")
    rc, _, err = _cli(capsys, "sweep", "s.yaml", "--out", "o", "--workers", "1")
    assert rc == 2
    _one_error_line(err, "s.yaml: grid: disturbance.scale: must be finite")
    assert not (tmp_path / "o").exists()


# ---------------------------------------------------------------------------- 6. the viewer's arguments
@pytest.mark.parametrize("args, message", [(["--port", "99999"], "--port 99999: must be in 0..65535"),
                                           (["--port", "-1"], "--port -1: must be in 0..65535"),
                                           (["--host", "256.1.1.1"], "--host 256.1.1.1: not a valid IPv4 address"),
                                           (["--host", "no-such-host.invalid"], "--host no-such-host.invalid: cannot "
                                                                                "resolve this name"),
                                           (["--model", "nosuch.xml"], "model.path: 'nosuch.xml'")])
def test_bad_viewer_arguments_fail_before_the_server_starts(tmp_path, monkeypatch, capsys, args, message):
    # in this process: the refusal is the command's, before serve() (a server that would start is recorded, not run)
    monkeypatch.chdir(tmp_path)
    started = []
    monkeypatch.setattr("quad_mj.apps.viewer.serve", lambda cfg, **kw: started.append(kw))
    rc, out, err = _cli(capsys, "view", *args)
    assert rc == 2 and started == []
    assert out == ""  # no banner: no server was started
    _one_error_line(err, message)


def test_a_viewer_beyond_loopback_warns_that_anyone_can_control_it(monkeypatch, capsys):
    started = []
    monkeypatch.setattr("quad_mj.apps.viewer.serve", lambda cfg, **kw: started.append(kw))
    assert main(["view", "--host", "0.0.0.0", "--port", "0"]) == 0
    err = capsys.readouterr().err
    assert "no authentication" in err and "anyone who can reach port 0" in err and started
    assert main(["view", "--host", "127.0.0.1", "--port", "0"]) == 0
    assert capsys.readouterr().err == ""


# ---------------------------------------------------------------------------- 7. silently accepted before
@pytest.mark.parametrize("settings, message", [
    (["sim.duration=5", "events.mass_drop.fraction=0.2"], "events.mass_drop.time: 7 s is not inside the run"),
    (["sim.physics_hz=1", "sim.control_hz=1"], "sim.physics_hz: must be in [50, 1e+06] Hz"),
    (["sim.duration=1", "sim.log_every=1001"], "sim.log_every: 1001 is more than the run's 1000 control ticks"),
])
def test_settings_that_cannot_mean_what_they_say_are_refused(tmp_path, monkeypatch, capsys, settings, message):
    monkeypatch.chdir(tmp_path)
    rc, _, err = _cli(capsys, "run", *[a for s in settings for a in ("--set", s)], "--out", "o")
    assert rc == 2
    _one_error_line(err, message)


def test_a_mass_drop_varied_after_the_end_of_a_sweep_is_refused(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.yaml").write_text("set:\n  sim.duration: 3.0\ngrid:\n  events.mass_drop.fraction: [0.1, 0.3]\n")
    rc, _, err = _cli(capsys, "sweep", "s.yaml", "--out", "o", "--workers", "1")
    assert rc == 2
    _one_error_line(err, "events.mass_drop.time: 7 s is not inside the run")


@pytest.mark.parametrize("cmd", ["run", "sweep"])
def test_empty_files_are_refused(tmp_path, monkeypatch, capsys, cmd):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "e.yaml").write_text("# nothing here\n")
    rc, _, err = _cli(capsys, cmd, "e.yaml", "--out", "o")
    assert rc == 2
    _one_error_line(err, "e.yaml: the file is empty")


def test_duplicate_yaml_keys_are_refused(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "d.yaml").write_text("sim:\n  duration: 1.0\n  duration: 2.0\n")
    rc, _, err = _cli(capsys, "run", "d.yaml", "--out", "o")
    assert rc == 2
    _one_error_line(err, "d.yaml: line 3: not valid YAML (duplicate key 'duration')")


@pytest.mark.parametrize("cmd", ["run", "sweep"])
def test_an_integer_too_long_for_python_is_a_yaml_error_with_its_line(tmp_path, monkeypatch, capsys, cmd):
    """Python refuses to read an int of more than 4300 digits (ValueError): a sweep's random.seed or
    a config value of 5000 digits is one line naming the file and the line."""
    monkeypatch.chdir(tmp_path)
    text = ("sim:\n  seed: " if cmd == "run" else
            "random:\n  samples: 2\n  seed: ") + "1" * 5000 + "\n"
    if cmd == "sweep":
        text += "  params: {disturbance.scale: {uniform: [0.5, 2.0]}}\n"
    (tmp_path / "x.yaml").write_text(text)
    rc, _, err = _cli(capsys, cmd, "x.yaml", "--out", "o")
    assert rc == 2
    _one_error_line(err, f"x.yaml: line {2 if cmd == 'run' else 3}: not valid YAML (an integer of 5000 characters")
    assert not (tmp_path / "o").exists()


# ---------------------------------------------------------------------------- 8. valid numbers
def test_yaml_floats_in_every_common_form_are_numbers(tmp_path):
    assert load_config(overrides=["disturbance.scale=1e-3"]).disturbance.scale == 1e-3
    (tmp_path / "f.yaml").write_text("disturbance:\n  scale: 2e0\ncontroller:\n  rbf:\n    w_max: 1E6\n"
                                     "sim:\n  box_max: [5e1, +5.0e+1, 50]\n")
    cfg = load_config(tmp_path / "f.yaml")
    assert (cfg.disturbance.scale, cfg.controller.rbf.w_max, cfg.sim.box_max) == (2.0, 1e6, [50.0, 50.0, 50.0])


# ---------------------------------------------------------------------------- 9. minor
def test_an_mjcf_with_a_nan_mass_is_one_line(tmp_path, monkeypatch, capfd):
    monkeypatch.chdir(tmp_path)
    from quad_mj.paths import bundled_models

    src = bundled_models()["paper_quad"].parent / "quad.xml"
    text = src.read_text()
    bad = text.replace('mass="0.468"', 'mass="nan"')
    assert bad != text
    (tmp_path / "nan.xml").write_text(bad)
    rc = main(["run", "--model", "nan.xml", "--out", "o"])
    out, err = capfd.readouterr()
    assert rc == 2 and out == ""
    _one_error_line(err, "nan.xml")


def test_an_unstable_run_writes_no_mujoco_log_in_the_cwd(tmp_path, monkeypatch, capfd):
    monkeypatch.chdir(tmp_path)
    rc = main(["run", "--quiet", "--set", "disturbance.scale=1e300", "--set", "sim.duration=1", "--out", "o"])
    out, err = capfd.readouterr()
    assert rc == 1 and "WARNING" not in out + err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


@pytest.mark.slow
def test_a_killed_run_leaves_no_staging_folder(tmp_path, monkeypatch):
    """SIGKILL during the simulation: nothing is left (the results are staged only while they
    are written, and a staging folder of a dead process is removed by the next run)."""
    long_run = ["--set", "sim.duration=100000", "--set", "sim.log_every=1000", "--set", "trajectory.kind=hover"]
    p = subprocess.Popen([QUAD_MJ, "run", "--quiet", *long_run, "--out", "res"], cwd=tmp_path,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    time.sleep(0.5)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not _is_simulating(p.pid):
        time.sleep(0.2)
    time.sleep(1.0)
    p.kill()
    p.communicate(timeout=60)
    assert list(tmp_path.iterdir()) == []
    dead = tmp_path / ".res.staging-999999999-0123abcd"  # a staging folder of a process that is gone
    dead.mkdir()
    (dead / "log.npz").write_text("half")
    monkeypatch.chdir(tmp_path)  # the next run: in this process (only the killed one needs its own)
    assert main(["run", "--quiet", "--set", "sim.duration=0.2", "--out", "res"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]


def _is_simulating(pid: int) -> bool:
    """True once the process has spent a few CPU seconds (imports done, stepping)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return True
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK") > 3.0


def test_the_divergence_status_says_where_the_log_ends():
    cfg = load_config(overrides=["sim.duration=2", "sim.box_max=[0.05, 50, 50]"])
    log = Simulation(cfg).run()
    assert log["status"].endswith(f"(the log ends at t={log['t'][-1]:.4f} s)"), log["status"]
    saved = json.loads(json.dumps(str(log["status"])))
    assert "diverged at t=" in saved and float(saved.split("t=")[1].split(" ")[0]) > log["t"][-1]


def test_run_folder_holds_a_readable_log(tmp_path, monkeypatch, capsys):
    """(The new folder machinery still writes what `quad-mj run` always wrote.)"""
    monkeypatch.chdir(tmp_path)
    assert _cli(capsys, "run", "--quiet", "--set", "sim.duration=0.2", "--out", "a/b/c")[0] == 0
    assert load_log(tmp_path / "a" / "b" / "c")["status"] == "completed"


# ---------------------------------------------------------------------------- file-system limits, pipes
@pytest.mark.parametrize("argv", [["run", "--out", "{L}", "--set", "sim.duration=0.05"], ["inspect", "{L}.xml"],
                                  ["run", "{L}.yaml"], ["run", "--model", "{L}.xml"], ["sweep-plot", "{L}"],
                                  ["sweep", "s.yaml", "--out", "{L}"]],
                         ids=["run-out", "inspect", "run-config", "run-model", "sweep-plot", "sweep-out"])
def test_a_file_name_too_long_is_one_line(tmp_path, monkeypatch, capsys, argv):
    monkeypatch.chdir(tmp_path)
    _sweep_file(tmp_path / "s.yaml")
    quiet = ["--quiet"] if argv[0] in ("run", "sweep") else []
    rc, _, err = _cli(capsys, *(a.replace("{L}", "a" * 300) for a in argv), *quiet)
    assert rc == 2
    _one_error_line(err, "File name too long")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.yaml"]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs sh")
def test_a_closed_pipe_ends_the_output_quietly(tmp_path):
    p = subprocess.run(["sh", "-c", f"'{QUAD_MJ}' inspect paper_quad | head -1"], capture_output=True, text=True,
                       timeout=120)
    assert p.stdout.startswith("model ") and p.stderr == "", p.stderr


def test_a_folder_or_a_dangling_link_given_as_the_config_says_so(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "cfgdir").mkdir()
    (tmp_path / "gone.yaml").symlink_to(tmp_path / "nowhere.yaml")
    for name, what in (("cfgdir", "a folder"), ("gone.yaml", "a dangling link")):
        rc, _, err = _cli(capsys, "run", name, "--quiet")
        assert rc == 2
        _one_error_line(err, f"config: '{name}' is {what}, not a config file")


def test_a_huge_value_is_not_echoed_whole(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    rc, _, err = _cli(capsys, "run", "--set", "controller.name=" + "x" * 100_000, "--quiet")
    assert rc == 2
    _one_error_line(err, "controller.name", "characters) ...")
    assert len(err) < 1200


# ---------------------------------------------------------------------------- sweep sizes, workers, resume paths
@pytest.mark.parametrize("section", [
    "random: {samples: 1000000000, params: {disturbance.scale: {uniform: [0.5, 2.0]}}}",
    "grid: {" + ", ".join(f"{k}: [{', '.join(map(str, range(1000)))}]"
                          for k in ("sim.seed", "disturbance.scale", "plant.motor_tau", "sim.initial_yaw")) + "}",
])
def test_a_sweep_of_a_billion_runs_is_refused_at_once(tmp_path, monkeypatch, capsys, section):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.yaml").write_text(f"set: {{sim.duration: 0.1}}\n{section}\n")
    rc, out, err = _cli(capsys, "sweep", "s.yaml", "--out", "o", "--workers", "1")
    assert rc == 2 and "running" not in out
    _one_error_line(err, "s.yaml: ", "runs, more than the 100,000 a sweep may have")
    assert not (tmp_path / "o").exists()


def test_workers_beyond_the_limit_are_refused_before_anything_is_written(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    _sweep_file(tmp_path / "s4.yaml", duration=0.1, scales=(0.5, 1.0, 1.5, 2.0))
    rc, out, err = _cli(capsys, "sweep", "s4.yaml", "--out", "o", "--workers", "99999999999999999999")
    assert rc == 2 and "running" not in out
    _one_error_line(err, "--workers: must be an integer in 1..4096, got 99999999999999999999")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("folder", ["sweep.yaml", "results.csv"])
def test_resume_over_a_folder_where_a_file_belongs_is_one_line(tmp_path, monkeypatch, capsys, folder):
    monkeypatch.chdir(tmp_path)
    _sweep_file(tmp_path / "s4.yaml", duration=0.1, scales=(0.5, 1.0, 1.5, 2.0))
    (tmp_path / "o" / folder).mkdir(parents=True)
    if folder != "results.csv":
        (tmp_path / "o" / "results.csv").touch()
    rc, out, err = _cli(capsys, "sweep", "s4.yaml", "--out", "o", "--resume", "--workers", "1")
    assert rc == 2 and "running" not in out
    _one_error_line(err, f"--resume: o/{folder}: exists and is not a file")
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == sorted({folder, "results.csv"})
    assert (tmp_path / "o" / folder).is_dir() and not list((tmp_path / "o" / folder).iterdir())
    if folder != "results.csv":
        assert (tmp_path / "o" / "results.csv").read_bytes() == b""


def test_save_logs_into_a_runs_file_is_one_line_before_writing(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    _sweep_file(tmp_path / "s.yaml", duration=0.1, scales=(0.5,))
    assert _cli(capsys, "sweep", "s.yaml", "--out", "o", "--workers", "1", "--quiet")[0] == 0
    before = {p.name: p.read_bytes() for p in (tmp_path / "o").iterdir()}
    (tmp_path / "o" / "runs").write_text("")
    rc, _, err = _cli(capsys, "sweep", "s.yaml", "--out", "o", "--resume", "--save-logs", "--workers", "1")
    assert rc == 2
    _one_error_line(err, "--save-logs: o/runs: exists and is not a folder")
    assert {p.name: p.read_bytes() for p in (tmp_path / "o").iterdir() if p.name != "runs"} == before


def test_sweep_plot_into_a_summary_folder_is_refused_before_the_sweep_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    _sweep_file(tmp_path / "s.yaml", duration=0.1, scales=(0.5,))
    assert _cli(capsys, "sweep", "s.yaml", "--out", "o", "--workers", "1", "--quiet")[0] == 0
    before = (tmp_path / "o" / "results.csv").read_bytes()
    (tmp_path / "o" / "summary.md").mkdir()
    _sweep_file(tmp_path / "s.yaml", duration=0.1, scales=(0.5, 1.0))  # one more run to do
    rc, out, err = _cli(capsys, "sweep", "s.yaml", "--out", "o", "--resume", "--plot", "--workers", "1")
    assert rc == 2 and "running" not in out
    _one_error_line(err, "o/summary.md: exists and is not a file")
    assert (tmp_path / "o" / "results.csv").read_bytes() == before and not (tmp_path / "o" / "plots").exists()


# ---------------------------------------------------------------------------- 8. the viewer's process
def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start_viewer(tmp_path: Path, port: int) -> subprocess.Popen:
    env = {**os.environ, "QUAD_MJ_NO_JIT": "1"}  # no compile: the test is about the process, not the flight
    # Ctrl-C as at a terminal: a suite started in the background (`cmd &` in a script) ignores SIGINT,
    # and an ignored signal stays ignored in every child (a viewer there rightly keeps running)
    return subprocess.Popen([QUAD_MJ, "view", "--port", str(port), "--set", "sim.duration=2"], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _wait_banner(p: subprocess.Popen) -> str:
    seen = []
    for _ in range(40):  # viser's own box comes first
        line = p.stdout.readline()  # "quad-mj viewer: http://127.0.0.1:PORT"
        seen.append(line)
        if line.startswith("quad-mj viewer: http://") or not line:
            break
    assert line.startswith("quad-mj viewer: http://"), (seen, p.poll())
    return line


@pytest.mark.parametrize("sig, code, said", [(signal.SIGTERM, 143, "quad-mj: terminated (SIGTERM)"),
                                             (signal.SIGINT, 130, "quad-mj: interrupted")])
@pytest.mark.slow
def test_a_signalled_viewer_exits_as_run_does(tmp_path, sig, code, said):
    p = _start_viewer(tmp_path, 0)
    try:
        _wait_banner(p)
        p.send_signal(sig)
        _, err = p.communicate(timeout=60)
    finally:
        p.kill()
    assert p.returncode == code and err.strip().splitlines() == [said], (p.returncode, err)


@pytest.mark.slow
def test_two_viewers_started_at_once_on_one_port_the_second_is_refused(tmp_path):
    port = _free_port()
    ps = [_start_viewer(tmp_path, port) for _ in range(2)]  # the same instant: both pass the pre-check
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and all(p.poll() is None for p in ps):
            time.sleep(0.1)
        done = [p for p in ps if p.poll() is not None]
        assert len(done) == 1, "both viewers are serving"
        err = done[0].stderr.read()
        assert done[0].returncode == 2
        _one_error_line(err, f"--port {port}: already in use on 127.0.0.1")
        alive = next(p for p in ps if p is not done[0])
        assert _wait_banner(alive).strip() == f"quad-mj viewer: http://127.0.0.1:{port}"
    finally:
        for p in ps:
            p.kill()
            p.communicate()


def test_a_port_that_is_not_a_number_is_one_line(tmp_path, capsys):
    rc, out, err = _cli(capsys, "view", "--port", "abc")
    assert rc == 2 and out == ""
    assert err == "quad-mj: error: --port 'abc': must be an integer in 0..65535 (0: any free port)\n"


def test_a_full_disk_while_a_sweep_appends_its_rows_names_results_csv(tmp_path, monkeypatch):
    """The append of a row to results.csv on a full disk (no file name in the OSError): one line
    naming the file, the rows before it kept."""
    import csv as _csv

    from quad_mj.studies import sweeps as sw
    from quad_mj.studies.executors import LocalExecutor

    spec = sw.parse_sweep({"set": {"sim.duration": 0.5}, "repeat_over": {"controller.name": ["pid", "se3"]}})
    plan = sw.plan(spec, tmp_path / "out")
    real = _csv.writer

    class Full:
        def __init__(self, f, **kw):
            self.w, self.n = real(f, **kw), 0

        def writerow(self, row):
            self.n += 1
            if self.n == 2:
                raise OSError(errno.ENOSPC, "No space left on device")
            self.w.writerow(row)

    monkeypatch.setattr(csv, "writer", Full)
    with pytest.raises(QuadMjError) as e:
        sw.execute(plan, LocalExecutor(workers=1))
    assert str(e.value).startswith(f"{tmp_path / 'out' / 'results.csv'}: cannot write: No space left on device")
    assert len(sw.read_results(tmp_path / "out" / "results.csv")) == 1
