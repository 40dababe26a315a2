"""Execution: a plan's runs on an executor, each row streamed to results.csv as it finishes,
and :func:`run_sweep`, load + plan + execute in one call."""

from __future__ import annotations

import csv
import dataclasses
import time
from collections import Counter
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from quad_mj.errors import QuadMjError

if TYPE_CHECKING:
    from quad_mj.studies.executors import Executor

from quad_mj.analysis.table import RESULTS_FILE, _cell, _csv_text
from quad_mj.studies.folder import Plan, _DirLock, _write_spec, plan
from quad_mj.studies.rows import _one_line, preload, run_group, run_one, write_run_files
from quad_mj.studies.spec import RUNS_DIR, RunSpec, SweepSpec, load_sweep


@dataclasses.dataclass
class SweepOutcome:
    """What :func:`execute` did."""

    out: Path
    total: int
    skipped: int
    ran: int
    counts: Counter[str]
    """status -> rows written by this call."""
    wall_time_s: float
    verdicts: Counter[str] = dataclasses.field(default_factory=Counter)
    """verdict (tracked, lost, diverged) -> rows written by this call (runs that raised have none)."""



def check_csv(save_logs: bool, csv: bool) -> None:
    """Refuse ``--csv`` without ``--save-logs`` (before a sweep plans anything).

    Raises:
      QuadMjError: csv without save_logs."""
    if csv and not save_logs:
        raise QuadMjError("--csv: the runs' log.csv files are written only with --save-logs")


def execute(p: Plan, executor: Executor, *, save_logs: bool = False,
            progress: Callable[[int, int], None] | None = None, batch: int = 1, csv: bool = False) -> SweepOutcome:
    """Run ``p.todo`` on ``executor``, streaming one row per finished run to ``results.csv``.

    save_logs: also write ``runs/<run_id>/`` (log.npz, metrics.json, config.yaml; with ``csv`` log.csv).

    progress: called as ``progress(done, total)`` after every run of this call.
    batch: fly up to this many compatible runs per task as one batched model
    (:func:`run_group`; same results, more runs per second).

    Raises:
      QuadMjError: another process is running a sweep into the same folder.
    """
    t0 = time.perf_counter()
    out = p.out
    runs_dir = out / RUNS_DIR
    check_csv(save_logs, csv)
    if save_logs and runs_dir.exists() and not runs_dir.is_dir():
        raise QuadMjError(f"--save-logs: {runs_dir}: exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    lock = p.lock or _DirLock(out)
    lock.acquire()
    try:
        return _execute(p, executor, save_logs, progress, t0, batch, csv)
    finally:
        lock.release()


def _execute(p: Plan, executor: Executor, save_logs: bool, progress: Callable[[int, int], None] | None,
             t0: float, batch: int = 1, csv_files: bool = False) -> SweepOutcome:
    from quad_mj.analysis.results import write_text

    out = p.out
    results = out / RESULTS_FILE
    try:  # (plan checked these paths; a folder appearing since, or a full disk, is still one line)
        _write_spec(p)
        if p.rewrite or not results.is_file() or results.stat().st_size == 0:
            text = _csv_text(p.columns, p.kept)
            write_text(results, text)
    except OSError as e:
        raise QuadMjError(f"{e.filename2 or e.filename or out}: cannot write: {e.strerror or e}") from None
    todo = p.todo
    shared = getattr(executor, "shared_filesystem", True)
    if save_logs:
        for r in todo:
            r.log_csv = csv_files
            if shared:
                r.log_dir = str((out / RUNS_DIR / r.run_id).resolve())
            else:
                r.return_log = True
    counts: Counter[str] = Counter()
    verdicts: Counter[str] = Counter()
    by_id = {r.run_id: r for r in todo}
    with open(results, "a", encoding="utf-8", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        n = 0
        for spec, res in _results(executor, todo, batch):
            n += 1
            row = res if isinstance(res, dict) else _error_row(spec, res)
            log = row.pop("_log", None)
            if log is not None:
                try:
                    _write_returned_log(out, by_id[spec.run_id], log, row)
                except Exception as e:
                    row.update(status="error", message=_one_line(f"saving the log: {type(e).__name__}: {e}"))
            try:
                w.writerow([_cell(row.get(c)) for c in p.columns])
                f.flush()
            except OSError as e:  # a full disk names no file: say which, and that the rows before are kept
                raise QuadMjError(f"{results}: cannot write: {e.strerror or e} (the rows before this one are kept: "
                                  "continue with --resume)") from None
            counts[str(row.get("status"))] += 1
            if row.get("verdict") is not None:
                verdicts[str(row["verdict"])] += 1
            if progress is not None:
                progress(n, len(todo))
    return SweepOutcome(out, len(p.runs), len(p.runs) - len(todo), len(todo), counts,
                        time.perf_counter() - t0, verdicts)


def _results(executor: Executor, todo: list[RunSpec], batch: int) -> Iterator[tuple[RunSpec, Any]]:
    """(spec, row or exception) for every run, as they finish: one task per run, or per
    group of up to ``batch`` runs that can share a batched model."""
    forks = getattr(executor, "forks_workers", None)
    forks = forks is not None and forks()  # (checked before a pool starts: its first task preloads)
    if batch <= 1:
        if forks and todo:
            preload(todo[:1])
        yield from executor.imap_unordered(run_one, todo)
        return
    from quad_mj.sim.batch import group_key

    by_key: dict[Any, list[RunSpec]] = {}
    for r in todo:
        try:  # every controller flies batched (the runner's lanes), grouped by airframe and time base
            key: Any = group_key(r.load())
        except Exception:  # noqa: BLE001 (run_one reports it)
            key = ("single", r.run_id)
        by_key.setdefault(key, []).append(r)
    groups = [g[i : i + batch] for g in by_key.values() for i in range(0, len(g), batch)]
    if forks and groups:
        preload(groups[0])
    for group, res in executor.imap_unordered(run_group, groups):
        if isinstance(res, BaseException):
            for spec in group:
                yield spec, res
        else:
            yield from zip(group, res)


def _error_row(spec: RunSpec, exc: BaseException) -> dict[str, Any]:
    return {"run_id": spec.run_id, "sample": spec.sample, **spec.varied, "status": "error",
            "message": _one_line(f"{type(exc).__name__}: {exc}")}


def _write_returned_log(out: Path, spec: RunSpec, log: Mapping[str, Any], row: Mapping[str, Any]) -> None:
    from quad_mj.analysis.metrics import METRIC_DOCS
    from quad_mj.config import load_config

    metrics = {k: row.get(k) for k in METRIC_DOCS}
    write_run_files(out / RUNS_DIR / spec.run_id, load_config(data=spec.config), log, metrics, csv=spec.log_csv)




def run_sweep(sweep: str | Path | SweepSpec, out: str | Path, *, executor: Executor | None = None,
              resume: bool = False, save_logs: bool = False,
              progress: Callable[[int, int], None] | None = None, csv: bool = False) -> SweepOutcome:
    """Load (if a path), plan and execute a sweep; the default executor runs in this process.

    Raises:
      ConfigError, QuadMjError: see :func:`plan`; nothing is written then.
    """
    from quad_mj.studies.executors import LocalExecutor

    spec = sweep if isinstance(sweep, SweepSpec) else load_sweep(sweep)
    p = plan(spec, out, resume=resume)
    ex = executor or LocalExecutor(workers=1)
    try:
        return execute(p, ex, save_logs=save_logs, progress=progress, csv=csv)
    finally:
        if executor is None:
            ex.close()
