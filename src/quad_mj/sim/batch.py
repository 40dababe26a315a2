"""Many vehicles at once: groups of runs in one MjModel, one compiled call per step.

:class:`BatchSimulation` is the :class:`~quad_mj.sim.runner.Runner` of N lanes: N configs that
share an airframe file and a time base (:func:`~quad_mj.sim.runner.group_key`) fly as N copies
of the airframe in one MjModel, and MuJoCo's control callback runs every lane's tick in
one compiled call. Controllers (any compiled one, quad-mj's or the user's; Python ones on
the slow path), gains, disturbances, mass drops, references and initial states may differ
per lane. The free bodies do not interact (contacts between copies are excluded,
:mod:`quad_mj.vehicle.groups`), so each vehicle flies as it does alone (``tests/integration/test_batch.py``
compares); an airframe that can touch the world flies one per model.

Measured here (``benchmarks/bench_throughput.py``): a group of a few tens of vehicles
per model, one process per core, beats one MjData per vehicle.

:func:`run_batched` splits any list of configs into compatible groups and runs them on
worker processes.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from typing import TYPE_CHECKING, Any

from quad_mj.config import Config
from quad_mj.errors import ConfigError, QuadMjError
from quad_mj.sim.runner import Runner, group_key
from quad_mj.vehicle.groups import LanesCoupledError

if TYPE_CHECKING:
    from concurrent.futures import Executor

__all__ = ["BatchSimulation", "group_key", "run_batched"]


class BatchSimulation(Runner):
    """N configs flown together in one MjModel (see the module docstring).

    Raises:
      ConfigError: the configs cannot share a model (different :func:`group_key`).
    """

    def run_metrics(self, progress: Callable[[float], None] | None = None) -> list[dict[str, Any]]:
        """Fly every vehicle to the end (a runner made with ``stream=N``), each lane's log rows folded
        into its metrics by the compiled step at every stretch's end (:mod:`quad_mj.sim.reduce`): no
        whole-run log is kept, no Python runs per stretch. Returns each lane's metrics, in order
        (their statuses are the lanes' ``status``); the numbers of
        :class:`quad_mj.analysis.metrics.MetricsReducer` fed the rows, but for a sum's last bits."""
        from quad_mj.analysis.metrics import MetricsReducer
        from quad_mj.sim.reduce import block_sums

        if self.stream is None:
            raise QuadMjError("runner: run_metrics() is for a runner made with stream=...")
        while not self.done:
            self.advance(self.stream)
            self.drain()
            if progress is not None:
                progress(self.step_index / self.n_steps)
        out = []
        for lane in self.lanes:
            if lane.status == "running":
                lane.status = "completed"
            red = MetricsReducer.from_sums(block_sums(self.arena, lane.metrics_at, lane.airframe.nu), lane.cfg.verdict)
            out.append(red.result(lane.status))
        return out

    def run(self, progress: Callable[[float], None] | None = None, chunk: int = 2000,
            copy: bool = True) -> list[dict[str, Any]]:
        """Fly every vehicle to the end; return their logs (the documented dicts), in order: copies,
        or (``copy=False``) views of the runner's arena (:meth:`quad_mj.sim.lane.Lane.log`)."""
        while not self.done:
            self.advance(chunk)
            if progress is not None:
                progress(self.step_index / self.n_steps)
        for lane in self.lanes:
            if lane.status == "running":
                lane.status = "completed"
        return [lane.log(copy) for lane in self.lanes]


def _run_group(cfgs: list[Config], reduce: Callable[[Config, dict[str, Any]], Any] | None = None,
               threads: bool = False) -> list[Any]:
    try:
        b = BatchSimulation(cfgs)
    except LanesCoupledError:  # an airframe that can touch the world: one vehicle per model
        return [out for c in cfgs for out in _run_group([c], reduce, threads)]
    if threads and not b.native:
        raise ConfigError(f"run_batched(threads=True): the group of '{cfgs[0].controller.name}' cannot step natively "
                          "(a Python controller, or numba off); run it on processes")
    if reduce is None:
        return b.run()
    return [reduce(c, lg) for c, lg in zip(cfgs, b.run(copy=False))]


def run_batched(cfgs: Sequence[Config], group_size: int = 8, workers: int | None = None,
                pool: Executor | None = None,
                reduce: Callable[[Config, dict[str, Any]], Any] | None = None,
                threads: bool = False) -> Iterator[tuple[int, Any]]:
    """Run every config in groups of at most ``group_size`` on ``workers`` processes
    (or on ``pool``, an executor kept warm by the caller).

    reduce: applied to (config, log) in the worker (e.g. the metrics), so that only its
    result travels back; a 20 s log at 1 kHz is ~5 MB.
    threads: run the groups on ``workers`` threads of this process instead (the native
    callback steps them with the GIL released; groups whose lanes are not all compiled, or a
    machine without the native callback, then run one at a time in the GIL). Measured here
    (``benchmarks/bench_throughput.py --threads``): not faster than processes yet, because a
    group still spends about a third of its time in Python (building lanes, sampling
    references, the logs); processes stay the default.
    Yields (index into cfgs, log or reduce's result) as groups finish (any order).
    """
    groups: dict[tuple, list[int]] = {}
    for i, c in enumerate(cfgs):
        groups.setdefault(group_key(c), []).append(i)
    jobs = [idx[j : j + group_size] for idx in groups.values() for j in range(0, len(idx), group_size)]
    workers = workers or os.cpu_count() or 1
    if pool is None and workers == 1:
        for job in jobs:
            yield from zip(job, _run_group([cfgs[i] for i in job], reduce))
        return
    from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor, as_completed  # (here: 20 ms of imports)

    own = pool is None
    ex = (ThreadPoolExecutor(max_workers=workers) if threads else ProcessPoolExecutor(max_workers=workers)) if own \
        else pool
    assert ex is not None
    try:
        futs = {ex.submit(_run_group, [cfgs[i] for i in job], reduce, threads): job for job in jobs}
        for f in as_completed(futs):
            yield from zip(futs[f], f.result())
    finally:
        if own:
            ex.shutdown()
