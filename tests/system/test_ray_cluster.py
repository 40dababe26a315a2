"""A real two-node Ray cluster (docs/ray_cluster.md): a head and a worker node started with
``ray start`` as separate processes, token authentication on, the sweep driven by
``quad-mj sweep --executor ray --address 127.0.0.1:PORT`` in a third process. The worker node
is killed (SIGKILL to its whole process group) mid-sweep and a replacement joins: the sweep
still ends with one row per run, the runs lost with the node are rows with status ``error``,
and ``--resume`` reruns exactly those.

The head has no CPUs, so every run executes on a worker node and the killed node surely had
runs in flight. Bounded: every node process runs under ``timeout`` (it stops by itself even if
this test process dies), the driver under a subprocess timeout; the nodes get 1 CPU and a
100 MB object store each. Deselect with ``-m "not ray_cluster"``. Skipped without ray.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from quad_mj.jit import cache_dir
from quad_mj.studies.sweeps import read_results

if importlib.util.find_spec("ray") is None:  # (not imported here: the nodes and drivers are other processes)
    pytest.skip("ray is not installed (pip install 'quad-mj[ray]')", allow_module_level=True)

pytestmark = pytest.mark.ray_cluster

RAY = str(Path(sys.executable).with_name("ray"))
# The head's GCS checks each node every 0.5 s and marks it dead after 4 failed checks in a row: the
# killed node's lost runs come back as errors ~2 s after the kill instead of Ray's default 3 s x 5
# (15 s of this test's time spent waiting). A check of a live but busy node still has Ray's default
# 10 s to answer, so a loaded machine does not lose a live node.
HEAD_ENV = {"RAY_health_check_period_ms": "500", "RAY_health_check_failure_threshold": "4"}
NODE_LIFETIME_S = 420  # every node process is killed by `timeout` after this, whatever happens
READY = "block forever"  # what `ray start --block` prints once its node is up
LOOPBACK = ("--node-ip-address", "127.0.0.1")  # every node on loopback: no traffic to the machine's own address
N_RUNS = 12  # the node is killed after 2 rows; a run is a few tenths of a second on a 1-CPU node
SWEEP = f"""\
set: {{sim.duration: 5.0}}
random:
  samples: {N_RUNS}
  seed: 5
  params:
    disturbance.scale: {{uniform: [0.5, 2.0]}}
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Cluster:
    """Ray nodes as separate process groups (``ray start --block``), all in one temp folder."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.port = _free_port()
        self.address = f"127.0.0.1:{self.port}"
        home = root / "home"
        home.mkdir()
        # HOME holds the cluster's token (~/.ray/auth_token), as on a real node; nothing else changes:
        # the compiled kernels stay where this session's are (a fresh HOME would make each worker
        # node compile them all again, a minute of the test's time that tests nothing of Ray)
        self.env = {**os.environ, "HOME": str(home), "RAY_USAGE_STATS_ENABLED": "0",
                    "PYTHONUNBUFFERED": "1", "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "1",
                    "QUAD_MJ_CACHE_DIR": str(Path(cache_dir()).parent)}
        # Every node and driver runs in a network namespace of its own with only loopback: a
        # multi-node Ray binds the machine's own address, which there is none of here, so all
        # the cluster's traffic stays on 127.0.0.1.
        self.netns = root / "netns"
        self.netns.touch()
        subprocess.run(["unshare", f"--net={self.netns}", "ip", "link", "set", "lo", "up"], check=True, timeout=30)
        self.inside = ["nsenter", f"--net={self.netns}"]
        self.nodes: list[subprocess.Popen[bytes]] = []

    def ray(self, *args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
        return subprocess.run([*self.inside, RAY, *args], env=self.env, capture_output=True, text=True,
                              timeout=timeout)

    def start_node(self, name: str, *args: str, must_start: bool = True,
                   env: dict[str, str] | None = None) -> subprocess.Popen[bytes]:
        """``ray start --block ARGS`` in its own process group (``env`` added to the cluster's); returns
        once the node is up (or, with ``must_start=False``, once the command has exited, refusing to start)."""
        return self.wait_node(self.launch_node(name, *args, env=env), name, must_start=must_start)

    def launch_node(self, name: str, *args: str, env: dict[str, str] | None = None) -> subprocess.Popen[bytes]:
        """``ray start --block ARGS`` in its own process group, not waiting for it (:meth:`wait_node`)."""
        log = self.root / f"{name}.log"
        cmd = [*self.inside, "timeout", "-k", "10", str(NODE_LIFETIME_S), RAY, "start", "--block",
               "--disable-usage-stats",
               "--object-store-memory", str(100 * 1024 * 1024), *args]
        with open(log, "wb") as f:
            p = subprocess.Popen(cmd, env={**self.env, **(env or {})}, stdout=f, stderr=subprocess.STDOUT,
                                 start_new_session=True)
        self.nodes.append(p)
        return p

    def wait_node(self, p: subprocess.Popen[bytes], name: str, must_start: bool = True) -> subprocess.Popen[bytes]:
        """Return once node ``name`` (started by :meth:`launch_node`) is up, or with ``must_start=False``
        once its command has exited, refusing to start."""
        log = self.root / f"{name}.log"
        t_end = time.monotonic() + 120
        while READY not in log.read_text(errors="replace"):
            if p.poll() is not None and not must_start:
                return p
            if p.poll() is not None or time.monotonic() > t_end:
                pytest.fail(f"ray node {name} did not start:\n{log.read_text(errors='replace')[-3000:]}")
            time.sleep(0.3)
        return p

    def kill(self, p: subprocess.Popen[bytes], sig: int = signal.SIGKILL) -> None:
        """Signal the node's whole process group (raylet, its workers, agents): the node is gone."""
        with contextlib.suppress(ProcessLookupError):
            os.killpg(p.pid, sig)
        with contextlib.suppress(subprocess.TimeoutExpired):
            p.wait(timeout=20)

    def stop(self) -> None:
        """SIGKILL to every node's whole process group at once. The cluster is thrown away with its
        temp folder, so there is nothing for a graceful stop to save: a SIGTERM and a 3 s grace cost the
        test 3.2 s, and a worker node's ``ray start --block`` did not end on SIGTERM anyway (its
        ``timeout -k 10`` killed it 10 s later). Nothing is left in /dev/shm either way."""
        for p in reversed(self.nodes):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGKILL)
        for p in self.nodes:
            with contextlib.suppress(subprocess.TimeoutExpired):
                p.wait(timeout=20)
        subprocess.run(["umount", str(self.netns)], capture_output=True, timeout=30)


@pytest.fixture
def cluster() -> Iterator[Cluster]:
    root = Path(tempfile.mkdtemp(prefix="qmj-ray-", dir="/tmp"))  # short: Ray's socket paths must fit
    c = Cluster(root)
    try:
        yield c
    finally:
        c.stop()
        shutil.rmtree(root, ignore_errors=True)


def _sweep(c: Cluster, spec: Path, out: Path, *extra: str) -> subprocess.Popen[str]:
    cmd = [*c.inside, sys.executable, "-m", "quad_mj.apps.cli", "sweep", str(spec), "--out", str(out),
           "--executor", "ray",
           "--address", c.address, "--save-logs", "--quiet", *extra]
    return subprocess.Popen(cmd, env=c.env, cwd=c.root, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _rows_written(out: Path) -> int:
    f = out / "results.csv"
    return max(0, len(f.read_text().splitlines()) - 1) if f.is_file() else 0


def _a_driver_without_the_token_gets_one_error_line(c: Cluster, spec: Path, out: Path) -> None:
    """Exit code 2, one quad-mj line naming the address, nothing written."""
    stranger = c.root / "stranger"
    stranger.mkdir()
    r = subprocess.run([*c.inside, sys.executable, "-m", "quad_mj.apps.cli", "sweep", str(spec), "--out", str(out),
                        "--executor", "ray", "--address", c.address, "--quiet"],
                       env={**c.env, "HOME": str(stranger)}, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    ours = [ln for ln in r.stderr.splitlines() if ln.startswith("quad-mj: ")]  # (Ray logs its INFO line first)
    assert ours == [r.stderr.splitlines()[-1]] and "Traceback" not in r.stderr
    assert ours[0].startswith(f"quad-mj: error: --executor ray: cannot connect to Ray at {c.address}: ")
    assert "token" in ours[0] and not out.exists()


def test_a_cluster_needs_its_token_and_survives_losing_a_worker_node(cluster: Cluster) -> None:
    c = cluster
    head_args = ("--head", "--port", str(c.port), "--num-cpus", "0", "--include-dashboard", "false", *LOOPBACK,
                 "--temp-dir", str(c.root / "r"))
    # Ray 2.61 has token authentication on by default: no token, no cluster
    p = c.start_node("head-without-token", *head_args, must_start=False)
    token_required = p.poll() is not None
    if token_required:
        assert "ray get-auth-token --generate" in (c.root / "head-without-token.log").read_text()
    else:  # an older Ray without token authentication by default: that head is a normal one
        c.kill(p)
    if token_required or c.ray("get-auth-token", "--help").returncode == 0:  # (each ray command: seconds)
        assert c.ray("get-auth-token", "--generate").returncode == 0
        assert (Path(c.env["HOME"]) / ".ray" / "auth_token").is_file()

    c.start_node("head", *head_args, env=HEAD_ENV)
    first = c.launch_node("worker1", "--address", c.address, "--num-cpus", "1", *LOOPBACK)
    spec = c.root / "sweep.yaml"
    spec.write_text(SWEEP)
    out = c.root / "out"

    if token_required:
        _a_driver_without_the_token_gets_one_error_line(c, spec, out)  # while the worker node starts
    c.wait_node(first, "worker1")
    driver = _sweep(c, spec, out)
    try:
        t_end = time.monotonic() + 240
        while _rows_written(out) < 2:  # the worker node is warm and busy
            assert driver.poll() is None, driver.communicate()
            assert time.monotonic() < t_end, "no rows from the cluster"
            time.sleep(0.2)
        c.kill(first)
        at_kill = _rows_written(out)
        c.start_node("worker2", "--address", c.address, "--num-cpus", "1", *LOOPBACK)  # a replacement joins
        stdout, stderr = driver.communicate(timeout=300)
    finally:
        if driver.poll() is None:
            driver.kill()
            driver.wait()
    assert at_kill < N_RUNS, "the node was killed after the sweep had finished"
    assert driver.returncode in (0, 1), stderr
    rows = read_results(out)
    assert len(rows) == N_RUNS and len({r["run_id"] for r in rows}) == N_RUNS  # every run has its row
    lost = [r for r in rows if r["status"] == "error"]
    assert driver.returncode == (1 if lost else 0)
    assert lost, "runs in flight on the killed node should be recorded as errors"
    print(f"killed at {at_kill}/{N_RUNS} rows; lost runs: {len(lost)}; message: {lost[0]['message']}")
    assert {r["status"] for r in rows} <= {"completed", "error"}
    for r in rows:  # the logs came back to the driver (no shared filesystem is assumed)
        if r["status"] == "completed":
            assert (out / "runs" / r["run_id"] / "log.npz").is_file()

    again = _sweep(c, spec, out, "--resume")
    stdout, stderr = again.communicate(timeout=300)
    assert again.returncode == 0, stderr
    assert f"{N_RUNS - len(lost)} already done; running {len(lost)} on" in stdout
    rows = read_results(out)
    assert len(rows) == N_RUNS and {r["status"] for r in rows} == {"completed"}
    assert {r["run_id"] for r in lost} <= {r["run_id"] for r in rows}
