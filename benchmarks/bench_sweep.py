"""Sweep wall time, this checkout against another one side by side, and where a sweep's CPU time goes.

Each round runs, old then new (``--old PYTHON``: the Python of another checkout's venv; without
it only this checkout runs):

* a two-run sweep of 1 s flights (the paper's scenario, GFTSM-RBF and GFTSM) on the default workers;
* with ``--mc``: the 200-run Monte Carlo (``configs/sweeps/monte_carlo.yaml --batch 8``), whose
  two results.csv are then compared (every column but wall_time_s: the cells that differ and the
  largest relative difference of a number).

``--expand N`` times the expansion of an N-run sweep (N random draws of the paper's scenario): what
a sweep's parent does before its first flight, building and checking every run's config.

``--profile`` runs the Monte Carlo once more under py-spy (``pip install py-spy``; every process of
the command, 100 samples/s; with ``--old``, each side's) and prints the share of its CPU samples
(threads waiting in a poll or a lock left out) inside the compiled closed loop: MuJoCo's
``mj_step``, which calls the controllers, the plant's loads and the log rows natively, against the
rest (imports, building the models, the metrics, the parent's bookkeeping). ``--profile-rounds K``
profiles K times per side, in turns, and prints each share's every round and median: one profile's
split moves by a few points with the machine's speed.

    python benchmarks/bench_sweep.py [--old ../main/.venv/bin/python] [--rounds 3] [--mc] [--expand N]
                                     [--profile [--profile-rounds K]]
"""

from __future__ import annotations

import argparse
import collections
import csv
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MC = ROOT / "configs" / "sweeps" / "monte_carlo.yaml"
TWO = """base: paper
set:
  sim.duration: 1.0
repeat_over:
  controller.name: [gftsm_rbf, gftsm]
"""
DRAWS = """base: paper
set:
  sim.duration: 1.0
random:
  samples: {n}
  seed: 1
  params:
    disturbance.scale: {{uniform: [0.5, 2.0]}}
"""
_EXPAND = """
import sys, time
from quad_mj.studies.sweeps import expand, load_sweep
spec = load_sweep(sys.argv[1])
t0 = time.perf_counter()
runs = expand(spec)
print(time.perf_counter() - t0, len(runs))
"""
IDLE = ("wait_pidfd", "select (selectors", "Condition.wait", "_recv_bytes", "poll (", "wait (threading",
        "_wait_for_tstate_lock", "accept (socket")


def sweep(python: str, spec: Path, out: Path, *extra: str) -> float:
    """Wall seconds of ``python -m quad_mj.apps.cli sweep spec --out out --quiet extra``."""
    t0 = time.perf_counter()
    subprocess.run([python, "-m", "quad_mj.apps.cli", "sweep", str(spec), "--out", str(out), "--quiet", *extra],
                   check=True, stdout=subprocess.DEVNULL, cwd=ROOT)
    return time.perf_counter() - t0


def expansion(python: str, spec: Path) -> float:
    """Seconds ``python``'s checkout takes to expand ``spec`` (in one process, imports left out)."""
    out = subprocess.run([python, "-c", _EXPAND, str(spec)], check=True, capture_output=True, text=True, cwd=ROOT)
    return float(out.stdout.split()[0])


def compare(a: Path, b: Path) -> tuple[int, int, float]:
    """(cells, cells that differ, largest relative difference) of two results.csv, wall_time_s left out.

    Raises:
      SystemExit: other run ids or columns, or a text cell that differs.
    """
    def rows(p: Path) -> dict[str, dict[str, str]]:
        with open(p, newline="", encoding="utf-8") as f:
            return {r["run_id"]: r for r in csv.DictReader(f)}

    ra, rb = rows(a), rows(b)
    if ra.keys() != rb.keys():
        raise SystemExit(f"{a} and {b}: other run ids")
    cells = differ = 0
    worst = 0.0
    for rid, x in ra.items():
        y = rb[rid]
        if list(x) != list(y):
            raise SystemExit(f"{a} and {b}: other columns")
        for k in x:
            if k == "wall_time_s":
                continue
            cells += 1
            if x[k] == y[k]:
                continue
            differ += 1
            try:
                fx, fy = float(x[k]), float(y[k])
            except ValueError:
                raise SystemExit(f"run {rid}, {k}: {x[k]!r} against {y[k]!r}") from None
            worst = max(worst, abs(fx - fy) / max(abs(fx), abs(fy)))
    return cells, differ, worst


_LOOP_LINE = """
import inspect
from quad_mj.sim.runner import Runner
lines, first = inspect.getsourcelines(Runner.advance)
print(next(first + i for i, ln in enumerate(lines) if "mj_step(m, d" in ln))
"""


def _loop_line(python: str = sys.executable) -> str:
    """``Runner.advance (quad_mj/sim/runner.py:N)``: the frame of the mj_step call in ``python``'s
    checkout (each side's own line number), as py-spy names it."""
    n = subprocess.run([python, "-c", _LOOP_LINE], check=True, capture_output=True, text=True).stdout.split()[-1]
    return f"Runner.advance (quad_mj/sim/runner.py:{int(n)})"


def profile(out: Path, python: str = sys.executable, name: str = "new") -> dict[str, float]:
    """The Monte Carlo under py-spy (``python``'s checkout): the share of CPU samples in the compiled
    closed loop. py-spy samples without stopping the processes (``--nonblocking``): stopped to be
    sampled, the forkserver can miss its parent's exit and outlive the sweep, and py-spy waits for it."""
    spy = shutil.which("py-spy") or str(Path(sys.executable).parent / "py-spy")
    if not Path(spy).exists():
        raise SystemExit("--profile: py-spy not found (pip install py-spy)")
    raw = out / f"profile_{name}.txt"
    folder = out / f"mc_prof_{name}"
    shutil.rmtree(folder, ignore_errors=True)  # (a round before wrote it)
    subprocess.run([spy, "record", "--subprocesses", "--nonblocking", "--rate", "100", "--format", "raw", "-o",
                    str(raw), "--", python, "-m", "quad_mj.apps.cli", "sweep", str(MC), "--out",
                    str(folder), "--batch", "8", "--quiet"], check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL, cwd=ROOT)
    loop = _loop_line(python)
    parts: collections.Counter[str] = collections.Counter()
    for line in raw.read_text(encoding="utf-8", errors="replace").splitlines():
        m = re.search(r" (\d+)$", line)
        if not m:
            continue
        n, frames = int(m.group(1)), [f for f in line[: m.start()].split(";") if not f.startswith("process ")]
        if frames and any(k in frames[-1] for k in IDLE):
            continue
        stack = ";".join(frames)
        if loop in stack:
            parts["compiled closed loop (mj_step)"] += n
        elif "MetricsReducer" in stack or "compute_metrics" in stack:
            parts["metrics"] += n
        elif "Runner.__init__" in stack:
            parts["building the runners"] += n
        elif "_find_and_load" in stack:
            parts["imports"] += n
        elif "Runner.advance" in stack:
            parts["the rest of advance (events, inputs, native callback load)"] += n
        else:
            parts["the rest (parent, config, expand, pool)"] += n
    total = sum(parts.values())
    print(f"\nprofile of the Monte Carlo, {name} (py-spy, {total} CPU samples of every process):")
    for k, v in parts.most_common():
        print(f"  {100 * v / total:5.1f} %  {k}")
    in_loop = parts["compiled closed loop (mj_step)"]
    free = total - parts["metrics"] - parts["building the runners"]
    if in_loop and free:  # what the target (90 %) asks of the rest, with the loop as it is
        best, rest, room = 100 * in_loop / free, 100 * (total - in_loop) / total, 100 * in_loop / 9 / total
        print(f"  the loop's share if the metrics and the runners' building cost nothing: {best:.1f} %; "
              f"90 % leaves the rest {room:.1f} % of these samples (now {rest:.1f} %)")
    shares = {k: 100 * v / total for k, v in parts.items()} if total else {}
    if in_loop and free:
        shares["(the loop, with the metrics and the building at zero)"] = 100 * in_loop / free
    return shares


def profile_summary(rounds: dict[str, list[dict[str, float]]]) -> None:
    """Each category's share over the profile rounds, per side: every round's, and the median (the
    machine's speed moves one profile's split by a few points)."""
    print(f"\nthe profiles' shares over {max(len(v) for v in rounds.values())} rounds, % (each round's; median):")
    for name, runs in rounds.items():
        for k in sorted({k for r in runs for k in r}, key=lambda k: -runs[0].get(k, 0.0)):
            vals = [r.get(k, 0.0) for r in runs]
            med = sorted(vals)[len(vals) // 2]
            print(f"  {name} {k:60s} " + ", ".join(f"{v:4.1f}" for v in vals) + f"; {med:.1f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", metavar="PYTHON", help="the Python of another checkout's venv, run side by side")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--mc", action="store_true", help="also the 200-run Monte Carlo (--batch 8)")
    ap.add_argument("--expand", type=int, metavar="N", help="also the expansion of an N-run sweep")
    ap.add_argument("--profile", action="store_true", help="profile the Monte Carlo with py-spy")
    ap.add_argument("--profile-rounds", type=int, default=1, metavar="K",
                    help="with --profile: K profiles per side, in turns, and each share's median")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    two = tmp / "two.yaml"
    two.write_text(TWO, encoding="utf-8")
    draws = tmp / "draws.yaml"
    draws.write_text(DRAWS.format(n=args.expand or 1), encoding="utf-8")
    sides = [("old", args.old), ("new", sys.executable)] if args.old else [("new", sys.executable)]
    times: dict[str, dict[str, list[float]]] = {"two-run sweep, 1 s flights": {}, "Monte Carlo, 200 runs": {},
                                                f"expanding {args.expand or 0:,} runs": {}}
    try:
        for r in range(args.rounds):
            for name, py in sides:
                times["two-run sweep, 1 s flights"].setdefault(name, []).append(sweep(py, two, tmp / f"two_{name}_{r}"))
                if args.mc:
                    t = sweep(py, MC, tmp / f"mc_{name}_{r}", "--batch", "8")
                    times["Monte Carlo, 200 runs"].setdefault(name, []).append(t)
                if args.expand:
                    times[f"expanding {args.expand:,} runs"].setdefault(name, []).append(expansion(py, draws))
        print("wall s per round" + (" (old, new)" if args.old else ""))
        for what, by in times.items():
            for name, ts in by.items():
                print(f"  {what:28s} {name}: " + ", ".join(f"{t:.2f}" for t in ts))
            if "old" in by and "new" in by:
                ratios = sorted(n / o for o, n in zip(by["old"], by["new"]))
                print(f"  {what:28s} new / old: " + ", ".join(f"{x:.2f}" for x in ratios)
                      + f" (median {ratios[len(ratios) // 2]:.2f})")
        if args.mc and args.old:
            for r in range(args.rounds):
                cells, differ, worst = compare(tmp / f"mc_old_{r}" / "results.csv", tmp / f"mc_new_{r}" / "results.csv")
                print(f"  results.csv round {r + 1}: {cells} cells, {differ} differ, largest relative difference "
                      f"{worst:.2g} (text cells all equal)")
        if args.profile:
            shares: dict[str, list[dict[str, float]]] = {}
            for _ in range(max(1, args.profile_rounds)):
                for name, py in sides:
                    shares.setdefault(name, []).append(profile(tmp, py, name))
            if args.profile_rounds > 1:
                profile_summary(shares)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
