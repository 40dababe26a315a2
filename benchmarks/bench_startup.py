"""Whole-process start-up times of quad-mj's commands, optionally beside another checkout.

    python benchmarks/bench_startup.py [--repeat 3] [--cold] [--cold-repeat N] [--viewer] [--baseline DIR]

Each case is a fresh process timed from launch to exit (wall seconds, and the CPU seconds it
and its children used: on a shared machine the CPU time is the steadier figure), in turns with the
baseline's when ``--baseline`` names another checkout with its own ``.venv`` (e.g. main
checked out beside this one: ``git worktree add /tmp/main-base main`` and its
``scripts/setup.sh``); the table gives every run, the medians and new / baseline.

* ``help``: ``quad-mj --help``;
* ``run warm``: ``quad-mj run --quiet --out TMP`` of the paper's 20 s scenario, cache warm;
* ``run cold`` (``--cold``): the same with ``QUAD_MJ_CACHE_DIR`` a fresh empty folder (the
  first run on a new machine; about a minute per run on main);
* ``viewer warm`` (``--viewer``): a process that starts the viewer's server and loop
  (apps.viewer.app.ViewerApp on a free port) and exits when the vehicle has moved (sim time
  > 0): launch to a flying vehicle, without a browser;
* ``sweep 2x1s`` (``--sweep``): ``quad-mj sweep`` of two 1 s flights of the paper's scenario
  (``disturbance.scale`` 0.5 and 1.0), default workers, cache warm;
* ``deps floor`` (``--floor``): ``python -c "import numpy, mujoco, yaml, llvmlite.binding"`` with
  ``MUJOCO_GL=disable`` (as the command line sets it): the imports no warm run can do without, the
  floor under the other cases on this machine.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

VIEWER = """
import sys, time
from quad_mj.api import make_config
from quad_mj.apps.viewer.app import ViewerApp
app = ViewerApp(make_config(None), port=0)
app.start()
while app.sim_time <= 0.0:
    time.sleep(0.01)
app.stop()
"""


SWEEP = "base: paper\nset: {sim.duration: 1.0}\ngrid: {disturbance.scale: [0.5, 1.0]}\n"
FLOOR = "import numpy, mujoco, yaml, llvmlite.binding"


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _timed(cmd: list[str], env: dict[str, str], cwd: str) -> tuple[float, float]:
    """(wall s, CPU s) of one process."""
    t0, c0 = time.perf_counter(), _cpu()
    out = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True)
    dt, dc = time.perf_counter() - t0, _cpu() - c0
    if out.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({out.returncode}): {out.stderr[-800:]}")
    return dt, dc


def _case(checkout: Path, case: str, tmp: Path) -> tuple[float, float]:
    bin_ = checkout / ".venv" / "bin"
    # bytecode cached as on a user's machine: with PYTHONDONTWRITEBYTECODE (set on some CI images and on
    # this project's machines) every process would compile each source whose .pyc is missing or stale
    # (0.1-0.2 s of a warm run just after an edit, more in a checkout never run before)
    env = {k: v for k, v in os.environ.items() if k not in ("QUAD_MJ_CACHE_DIR", "PYTHONDONTWRITEBYTECODE")}
    if case == "help":
        return _timed([str(bin_ / "quad-mj"), "--help"], env, str(tmp))
    if case == "viewer warm":
        return _timed([str(bin_ / "python"), "-c", VIEWER], env, str(tmp))
    if case == "deps floor":
        return _timed([str(bin_ / "python"), "-c", FLOOR], {**env, "MUJOCO_GL": "disable"}, str(tmp))
    out = Path(tempfile.mkdtemp(dir=tmp)) / "run"
    if case == "sweep 2x1s":
        (tmp / "two.yaml").write_text(SWEEP)
        return _timed([str(bin_ / "quad-mj"), "sweep", str(tmp / "two.yaml"), "--quiet", "--out", str(out)], env,
                      str(tmp))
    if case == "run cold":
        env["QUAD_MJ_CACHE_DIR"] = tempfile.mkdtemp(dir=tmp)
    return _timed([str(bin_ / "quad-mj"), "run", "--quiet", "--out", str(out)], env, str(tmp))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--cold", action="store_true", help="also the cold first run (fresh cache folder)")
    ap.add_argument("--cold-repeat", type=int, help="runs of the cold case (default: --repeat)")
    ap.add_argument("--viewer", action="store_true", help="also launch to a moving vehicle in the viewer")
    ap.add_argument("--sweep", action="store_true", help="also a two-run sweep of 1 s flights")
    ap.add_argument("--floor", action="store_true", help="also the imports of numpy, MuJoCo, PyYAML and llvmlite alone")
    ap.add_argument("--baseline", type=Path, help="another checkout with its own .venv, run in turns")
    a = ap.parse_args()
    cases = (["help", "run warm"] + (["sweep 2x1s"] if a.sweep else []) + (["viewer warm"] if a.viewer else [])
             + (["deps floor"] if a.floor else []) + (["run cold"] if a.cold else []))
    trees = [("new", ROOT)] + ([("baseline", a.baseline.resolve())] if a.baseline else [])
    tmp = Path(tempfile.mkdtemp(prefix="bench_startup_"))
    try:
        for _, tree in trees:  # warm each checkout's caches (compiled steps, bytecode, the OS's files) first
            _case(tree, "run warm", tmp)
            if a.sweep:
                _case(tree, "sweep 2x1s", tmp)
            if a.viewer:
                _case(tree, "viewer warm", tmp)
        res: dict[tuple[str, str], list[tuple[float, float]]] = {}
        print(f"whole-process wall s (CPU s), in turns ({os.cpu_count()} CPUs)", flush=True)
        for case in cases:
            for _ in range(a.cold_repeat or a.repeat if case == "run cold" else a.repeat):
                for label, tree in trees:
                    w, c = _case(tree, case, tmp)
                    res.setdefault((case, label), []).append((w, c))
                    print(f"  {case:<12} {label:<9} {w:7.2f} ({c:.2f})", flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"{'case':<12} {'checkout':<9} {'runs, wall s (CPU s)':<44} {'median':>7}"
          + ("  new/baseline" if a.baseline else ""))
    for case in cases:
        for label, _ in trees:
            v = res[(case, label)]
            runs = ", ".join(f"{w:.2f} ({c:.1f})" for w, c in v)
            med = statistics.median(w for w, _ in v)
            line = f"{case:<12} {label:<9} {runs:<44} {med:7.2f}"
            if a.baseline and label == "new":
                line += f"  {med / statistics.median(w for w, _ in res[(case, 'baseline')]):.2f}"
            print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
