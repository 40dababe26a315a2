"""``quad-mj sweep`` and ``quad-mj sweep-plot``: parameter sweeps and Monte Carlo studies.

``quad-mj sweep SWEEP.yaml --out DIR`` runs every run of the sweep (format: see
:mod:`quad_mj.studies.sweeps`) and streams one row per run into ``DIR/results.csv``;
``quad-mj sweep-plot DIR`` draws the summary figures into ``DIR/plots/``. Exit codes:
0 every run was recorded and tracked; 1 some run raised an exception (status ``error``;
``--resume`` retries those) or, unless ``--allow-lost``, some flight was lost or diverged (its
row is recorded all the same); 2 bad input (one line, nothing written).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from quad_mj.errors import ConfigError, QuadMjError

__all__ = ["add_commands", "cmd_sweep", "cmd_sweep_plot"]


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register ``sweep`` and ``sweep-plot`` on the ``quad-mj`` sub-parsers."""
    s = sub.add_parser("sweep", help="parameter sweep / Monte Carlo: DIR/results.csv, one row per run",
                       description="Run a parameter sweep or Monte Carlo study (SWEEP.yaml: base, set, grid, "
                                   "cases, random, repeat_over; see docs/monte_carlo.md).")
    s.add_argument("sweep", metavar="SWEEP.yaml", help="the sweep file")
    s.add_argument("--out", required=True, metavar="DIR", help="output folder (must be new or empty, or --resume)")
    s.add_argument("--resume", action="store_true",
                   help="continue in DIR: skip runs already in results.csv (rows with status error are rerun)")
    s.add_argument("--force", action="store_true",
                   help="with --resume: continue even if SWEEP.yaml differs from the spec DIR was started with "
                        "(the old spec is kept as DIR/sweep.<hash>.yaml)")
    s.add_argument("--executor", choices=("local", "ray"), default="local",
                   help="local processes (default) or Ray (pip install 'quad-mj[ray]')")
    s.add_argument("--address", metavar="ADDR", help="Ray cluster to connect to (default: start a local instance)")
    s.add_argument("--workers", type=int, metavar="N",
                   help="parallel runs, 1..4096 (default: the number of CPUs; a sweep of under 250,000 physics "
                        "steps in all flies in this process)")
    s.add_argument("--batch", type=int, default=1, metavar="G",
                   help="fly up to G compatible runs per task in one batched model (same results; default 1)")
    s.add_argument("--save-logs", action="store_true",
                   help="also write DIR/runs/<run_id>/ (log.npz, metrics.json, config.yaml)")
    s.add_argument("--csv", action="store_true", help="with --save-logs: each run's log.csv too")
    s.add_argument("--plot", action="store_true", help="draw the summary figures (quad-mj sweep-plot) at the end")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.add_argument("--allow-lost", action="store_true",
                   help="exit 0 even when flights were lost or diverged (a study of where a controller fails; "
                        "default: exit 1)")
    from quad_mj.apps.common import add_gate_args

    add_gate_args(s, sweep=True)
    s.set_defaults(fn=cmd_sweep)

    p = sub.add_parser("sweep-plot", help="summary figures of a sweep folder into DIR/plots/",
                       description="Summary figures (DIR/plots/*.png) and table (DIR/summary.md) of a sweep.")
    p.add_argument("dir", metavar="DIR", help="a folder written by quad-mj sweep")
    p.add_argument("--summary", action="store_true",
                   help="print the summary table (Markdown; also written to DIR/summary.md) instead of drawing figures")
    p.set_defaults(fn=cmd_sweep_plot)


def _check_outputs(folder: Path, plots: bool) -> None:
    """Refuse, before anything is written, a ``summary.md`` (or ``plots``) that is not a file (a folder)."""
    targets = [(folder / "summary.md", "file")] + ([(folder / "plots", "folder")] if plots else [])
    for p, kind in targets:
        if p.exists() and not (p.is_file() if kind == "file" else p.is_dir()):
            raise QuadMjError(f"{p}: exists and is not a {kind}")


def _write_summary(folder: Path, table: str) -> None:
    from quad_mj.analysis.results import write_text

    p = folder / "summary.md"
    try:
        write_text(p, table)
    except OSError as e:
        raise QuadMjError(f"{p}: cannot write: {e.strerror or e}") from None


def _summary(folder: Path) -> str:
    """The summary table of ``folder``, also written to ``folder/summary.md``."""
    from quad_mj.studies.plots import summary_table

    _check_outputs(folder, plots=False)
    table = summary_table(folder / "results.csv")
    _write_summary(folder, table)
    return table


def _plots(folder: Path) -> list[Path]:
    """The summary figures and table of ``folder`` (every check before the first figure is written)."""
    from quad_mj.studies.plots import summary_table, sweep_plots

    _check_outputs(folder, plots=True)
    table = summary_table(folder / "results.csv")
    paths = sweep_plots(folder)
    _write_summary(folder, table)
    return paths


EXPAND_NOTICE_RUNS = 2000
"""Runs from which ``quad-mj sweep`` says, before it expands the sweep, that it builds their configs
(1.3 s or more on this project's machines)."""


def cmd_sweep(args: argparse.Namespace) -> int:
    """``quad-mj sweep``. Python's collector is off while the sweep sets up (its imports, the runs'
    configs: long-lived objects a collection walks for nothing, 0.1 s of the Monte Carlo's parent),
    then those objects are frozen out of its reach (``gc.freeze``, before any worker forks: a worker's
    collections skip what it inherited) and it runs again while the runs fly; at the end they are
    collectable again (``gc.unfreeze``: the command may run inside a longer process, a test's)."""
    import gc

    enabled = gc.isenabled()
    gc.disable()
    try:
        return _sweep(args, enabled)
    finally:
        gc.unfreeze()
        if enabled:
            gc.enable()


def _sweep(args: argparse.Namespace, gc_enabled: bool) -> int:
    import gc

    from quad_mj.studies.execute import check_csv
    from quad_mj.studies.executors import LocalExecutor, check_workers, make_executor

    if args.address is not None and args.executor != "ray":
        raise QuadMjError("--address: only with --executor ray")
    check_csv(args.save_logs, args.csv)
    check_workers(args.workers)
    if args.executor == "local" and args.workers is not None:  # its forkserver imports quad-mj while this process does
        LocalExecutor(args.workers).prestart()  # (without --workers a small sweep flies here: started below if not)

    from quad_mj.apps.common import Progress
    from quad_mj.studies.sweeps import execute, load_sweep, plan

    spec = load_sweep(args.sweep)
    if args.force and not args.resume:
        raise QuadMjError("--force: only with --resume")
    from quad_mj.apps.common import gate_spec

    gs = gate_spec(args, _sweep_checks(spec), aggregates=True)
    if spec.n_combinations >= EXPAND_NOTICE_RUNS and not args.quiet:  # (0.7-0.8 ms a run here: 100,000 take a minute)
        print(f"quad-mj: building and checking the configs of {spec.n_combinations:,} runs first",
              file=sys.stderr, flush=True)
    p = plan(spec, args.out, resume=args.resume, force=args.force)
    if args.plot:
        try:
            _check_outputs(p.out, plots=True)
        except BaseException:
            if p.lock is not None:
                p.lock.release()
            raise
    collapsed = spec.n_combinations - len(p.runs)
    ex = make_executor(args.executor, workers=args.workers, address=args.address, runs=p.todo)
    if isinstance(ex, LocalExecutor) and args.workers is None:
        ex.prestart()  # (a small sweep, flying in this process, starts none: 0.8 s of a two-run sweep's 2.6 s)
    where = f"ray ({args.address or 'local instance'})" if args.executor == "ray" else "local"
    print(f"sweep {spec.source}: {len(p.runs)} runs"
          + (f" ({collapsed} duplicate draws collapsed)" if collapsed else "")
          + (f", {len(p.runs) - len(p.todo)} already done" if args.resume else "")
          + f"; running {len(p.todo)} on {ex.workers} {where} worker{'s' if ex.workers != 1 else ''}")
    if p.stale:
        print(f"note: {p.stale} rows of {p.out / 'results.csv'} are not runs of this sweep (kept)")
    if not (isinstance(ex, LocalExecutor) and ex.workers == 1):  # (in this process each run says so itself)
        from quad_mj.warmup import sweep_notice

        notice = sweep_notice(p.todo)
        if notice:
            print(f"quad-mj: {notice}", file=sys.stderr, flush=True)
    bar = Progress("sweep", False if args.quiet else None)

    def progress(done: int, total: int) -> None:
        bar.label = f"sweep {done}/{total}"
        bar(done / total)

    gc.freeze()  # (set up: what is alive now lives to the end)
    if gc_enabled:
        gc.enable()
    try:
        if args.batch < 1:
            raise ConfigError(f"--batch: must be >= 1, got {args.batch}")
        res = execute(p, ex, save_logs=args.save_logs, progress=progress, batch=args.batch, csv=args.csv)
    except KeyboardInterrupt as e:  # main() prints it, with this, on one line
        bar.close()
        e.args = (f"the finished runs are in {p.out / 'results.csv'}: continue with --resume",)
        raise
    finally:
        ex.close()
    bar.close()
    c = res.counts
    v = res.verdicts
    print(f"{res.ran} runs in {res.wall_time_s:.1f} s: {v['tracked']} tracked, {v['lost']} lost, {v['diverged']} "
          f"diverged, {c['error']} errors" + (f" ({res.skipped} skipped: already done)" if res.skipped else ""))
    print(f"wrote {p.out}/ (results.csv, sweep.yaml{', runs/' if args.save_logs else ''})")
    if args.plot:
        paths = _plots(p.out)
        print(f"wrote {len(paths)} figures into {p.out / 'plots'}/ and {p.out / 'summary.md'}")
    failed = v["lost"] + v["diverged"]
    if failed and not args.allow_lost:
        print(f"exit 1: {failed} flight{'s' if failed != 1 else ''} lost or diverged (results.csv column verdict; "
              "--allow-lost exits 0)")
    ok = _judge_rows(args, gs, p.out)
    return 1 if c["error"] or (failed and not args.allow_lost) or not ok else 0


def _sweep_checks(spec: Any) -> list[Any]:
    """The sweep's checks: its ``checks:`` section and its base config's (run checks, on every row)."""
    from quad_mj.checks import parse_checks
    from quad_mj.config import read_yaml

    own = list(spec.checks)
    if spec.base_path is not None:  # its section as written: plan() loads and validates the whole base itself
        data = read_yaml(spec.base_path)
        raw = data.get("checks") if isinstance(data, dict) else None
        own += parse_checks(raw, f"{spec.base_path}: checks", aggregates=False)
    return own


def _judge_rows(args: argparse.Namespace, gs: Any, out: Path) -> bool:
    """The gate over every row of ``out/results.csv`` (a resumed sweep's earlier rows included)."""
    from quad_mj.apps.common import finish_gate
    from quad_mj.checks.gate import Flight
    from quad_mj.checks.report import SUMMARY_ENV
    from quad_mj.studies.sweeps import read_results

    if not (gs.checks or gs.baseline_rows is not None or gs.junit or gs.summary or os.environ.get(SUMMARY_ENV)):
        return True
    rows = read_results(out / "results.csv")
    flights = []
    for r in rows:
        tracked = r.get("verdict") == "tracked" and r.get("status") == "completed"
        text = str(r.get("verdict_text") or r.get("message") or r.get("status"))
        flights.append(Flight(str(r["run_id"]), r, tracked or (args.allow_lost and r.get("status") != "error"),
                              text, float(r.get("wall_time_s") or 0.0)))
    figures = sorted((out / "plots").glob("*.png")) if (out / "plots").is_dir() else []
    return finish_gate(args, gs, flights, out, rows=rows, figures=figures)


def cmd_sweep_plot(args: argparse.Namespace) -> int:
    """``quad-mj sweep-plot``."""
    folder = Path(args.dir)
    if not (folder / "results.csv").is_file():
        raise QuadMjError(f"{folder}: no results.csv (not a sweep folder)")
    if args.summary:
        print(_summary(folder), end="")
        return 0
    paths = _plots(folder)
    print(f"wrote {len(paths)} figures into {folder / 'plots'}/ and {folder / 'summary.md'}")
    return 0
