"""How a local sweep picks its worker processes (quad_mj.studies.executors)."""

from __future__ import annotations

from quad_mj.studies.executors import SMALL_SWEEP_STEPS, local_workers, make_executor
from quad_mj.studies.spec import RunSpec


def _runs(n: int, duration: float, hz: float = 1000.0) -> list[RunSpec]:
    return [RunSpec(f"r{i}", i, None, {}, [], {"sim": {"duration": duration, "physics_hz": hz}}) for i in range(n)]


def test_a_small_sweep_without_workers_flies_in_this_process() -> None:
    """Two 1 s flights are 2,000 steps: a worker pool would start slower than they fly."""
    assert local_workers(_runs(2, 1.0), None) == 1
    ex = make_executor("local", runs=_runs(2, 1.0))
    assert ex.workers == 1


def test_a_large_sweep_without_workers_takes_every_cpu_and_workers_given_are_kept() -> None:
    big = _runs(200, 20.0)  # the Monte Carlo: 4,000,000 steps
    assert 200 * 20.0 * 1000.0 > SMALL_SWEEP_STEPS
    assert local_workers(big, None) is None  # LocalExecutor: one per CPU
    assert local_workers(_runs(2, 1.0), 2) == 2 and local_workers(big, 1) == 1
    assert local_workers(None, None) is None  # runs unknown: as before
    # the boundary: 12 paper flights (240,000 steps) fly here, 13 (260,000) in a pool
    assert local_workers(_runs(12, 20.0), None) == 1
    assert local_workers(_runs(13, 20.0), None) is None


def test_workers_are_forked_only_from_a_process_that_runs_no_other_thread(monkeypatch) -> None:  # noqa: ANN001
    """A process with no other thread forks its workers (they start with what it imported: no process
    imports quad-mj again); another thread (a notebook's, a viewer's) could be mid-way through holding a
    lock a child would inherit, so the workers then come from a forkserver."""
    import threading

    from quad_mj._lifeline import ENV
    from quad_mj.studies.executors import LocalExecutor

    monkeypatch.setenv(ENV, "0")  # (a forkserver context names this process there: undone after the test)
    ex = LocalExecutor(workers=2)
    alone = threading.active_count() == 1  # (pytest may run a thread of its own)
    assert ex._context().get_start_method() == ("fork" if alone else "forkserver")
    stop = threading.Event()
    t = threading.Thread(target=stop.wait, daemon=True)
    t.start()
    try:
        assert ex._context().get_start_method() == "forkserver"
    finally:
        stop.set()
        t.join()


def test_forks_workers_says_whether_a_pool_started_now_would_fork_from_this_process() -> None:
    """A caller loads ahead what the workers inherit only when they will be forked from it."""
    import threading

    from quad_mj.studies.executors import LocalExecutor

    assert not LocalExecutor(workers=1).forks_workers()  # (no pool: the calls run here)
    ex = LocalExecutor(workers=2)
    assert ex.forks_workers() == (threading.active_count() == 1)
    stop = threading.Event()
    t = threading.Thread(target=stop.wait, daemon=True)
    t.start()
    try:
        assert not ex.forks_workers()
    finally:
        stop.set()
        t.join()
