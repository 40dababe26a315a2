"""One run (or a group of runs batched as lanes) flown and reduced to its row of results.csv: the
pure function every executor calls, so results do not depend on the executor."""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # (a single run's files need no sweep spec: 10 ms of every `quad-mj run`)
    from quad_mj.studies.spec import RunSpec

# --------------------------------------------------------------------------- one run


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


#: physics steps a sweep's runner flies per stretch (its log buffer holds the rows of that many steps,
#: not the run's; the step folds each row into the metrics: :meth:`quad_mj.sim.batch.BatchSimulation.run_metrics`)
STREAM_STEPS = 5000


def _fly(specs: list[RunSpec], cfgs: list[Any], made: list[Any] | None = None
         ) -> tuple[Any, list[dict[str, Any]], list[dict[str, Any] | None]]:
    """Fly ``cfgs`` as one runner: (runner, metrics per run, log per run or None; ``made`` gets the
    runner once built). A run that writes or returns its log keeps it whole; otherwise its rows are
    reduced in the compiled step as the runner flies (:data:`STREAM_STEPS`)."""
    from quad_mj.analysis.metrics import compute_metrics

    sim = _runner(specs, cfgs)
    if made is not None:
        made.append(sim)
    if sim.stream is not None:
        return sim, sim.run_metrics(), [None] * len(cfgs)
    logs: list[dict[str, Any] | None] = list(sim.run(copy=False))  # views of the runner's arena
    return sim, [compute_metrics(lg, lane.cfg) for lg, lane in zip(logs, sim.lanes)], logs  # type: ignore[arg-type]


def _runner(specs: list[RunSpec], cfgs: list[Any]) -> Any:
    """The runner ``specs`` fly as: streaming (:data:`STREAM_STEPS`) unless a run keeps its whole log.
    ``cfgs``: their :meth:`~quad_mj.studies.spec.RunSpec.load` (checked by the expansion, or loaded
    just now: the runner does not validate them again)."""
    from quad_mj.sim.batch import BatchSimulation

    whole = any(s.log_dir or s.return_log for s in specs)
    return BatchSimulation(cfgs, stream=None if whole else STREAM_STEPS, checked=True)


def preload(specs: list[RunSpec]) -> None:
    """Load here what flying ``specs`` (one task's runs) loads first, without flying: the airframe and
    its model of len(specs) lanes, the step's machine code and its native callback. Workers forked
    from this process afterwards (:meth:`quad_mj.studies.executors.LocalExecutor.forks_workers`)
    inherit them instead of each loading them (about 0.15 s of CPU a worker for the Monte Carlo's
    groups of 8). Nothing compiles (a step not in the cache yet is compiled by a worker, as the
    sweep's compile notice says); a run that cannot be built is left to report its own error."""
    try:
        sim = _runner(specs, [s.load() for s in specs])
        if not sim.needs_compile:
            sim.compile()
    except Exception:  # noqa: BLE001 (its run reports it)
        return


def run_one(spec: RunSpec) -> dict[str, Any]:
    """Simulate one run and return its row (never raises for a failing run).

    A divergence gives status ``diverged`` (message: the simulation's status, metrics of
    the log up to then); an exception gives status ``error`` (message: type and text,
    after ``failed at t=... s:`` when it escaped the simulation loop).
    """
    t0 = time.perf_counter()
    made: list[Any] = []
    try:
        cfg = spec.load()
        sim, metrics, logs = _fly([spec], [cfg], made)
        lane = sim.lanes[0]  # lane.cfg: lifted off a floor (sim.floor_lift)
        return _row(spec, lane.cfg, lane.status, metrics[0], logs[0], time.perf_counter() - t0)
    except Exception as e:  # a failing run is a result, not a crash of the sweep
        status = str(made[0].lanes[0].status) if made else ""
        text = status if status.startswith("failed at") else f"{type(e).__name__}: {e}"
        row: dict[str, Any] = {"run_id": spec.run_id, "sample": spec.sample, **spec.varied}
        row.update(status="error", message=_one_line(text), wall_time_s=time.perf_counter() - t0)
        return row


def run_group(specs: list[RunSpec]) -> list[dict[str, Any]]:
    """:func:`run_one` for several runs at once, flown as one :class:`quad_mj.sim.batch.BatchSimulation`
    (bit-identical logs); runs that cannot share a model, or a group that fails, fly one by one.
    wall_time_s is the group's wall time divided among its runs."""
    if len(specs) == 1:
        return [run_one(specs[0])]
    t0 = time.perf_counter()
    try:
        cfgs = [s.load() for s in specs]
        sim, metrics, logs = _fly(specs, cfgs)
    except Exception:  # noqa: BLE001 (each run then records its own error, if any)
        return [run_one(s) for s in specs]
    wall = (time.perf_counter() - t0) / len(specs)
    return [_row(s, lane.cfg, lane.status, m, lg, wall) for s, lane, m, lg in zip(specs, sim.lanes, metrics, logs)]


def _row(spec: RunSpec, cfg: Any, status: str, metrics: dict[str, Any], log: dict[str, Any] | None,
         wall: float) -> dict[str, Any]:
    """The results row of a finished run (and its files, if asked for: ``log``, the whole log)."""
    row: dict[str, Any] = {"run_id": spec.run_id, "sample": spec.sample, **spec.varied}
    if status == "completed":
        row.update(status="completed", message="" if metrics["verdict"] == "tracked" else metrics["verdict_text"])
    elif status.startswith("diverged"):
        row.update(status="diverged", message=_one_line(status))
    else:
        row.update(status="error", message=_one_line(f"run ended with status '{status}'"))
    row.update(metrics)
    if log is not None:
        log["meta"] = {"run_id": spec.run_id, "sample": spec.sample, "varied": spec.varied}
        if spec.log_dir:
            write_run_files(Path(spec.log_dir), cfg, log, metrics, csv=spec.log_csv)
        if spec.return_log:
            row["_log"] = log
    row["wall_time_s"] = wall
    return row


def write_run_files(folder: Path, cfg: Any, log: Mapping[str, Any], metrics: Mapping[str, Any], *,
                    csv: bool = False) -> None:
    """``folder/`` log.npz, metrics.json (the metrics and the run's status), config.yaml, and with
    ``csv`` log.csv (atomic writes)."""
    from quad_mj.analysis.results import save_log, write_json, write_text
    from quad_mj.config import dump_config

    save_log(log, folder, csv=csv)
    write_json(folder / "metrics.json", {**metrics, "status": str(log.get("status", ""))})
    write_text(folder / "config.yaml", dump_config(cfg, absolute=True))
