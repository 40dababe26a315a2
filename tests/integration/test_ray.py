"""The Ray executor against a local Ray instance gives the rows of the local executor.

Skipped without ray (``pip install 'quad-mj[ray]'``). Starting Ray and its worker processes takes
10-20 s on 2 cores: one instance, started by one executor, serves the module's tests (its teardown
checks that the executor shuts down the instance it started).
"""

from __future__ import annotations

import importlib.util
from collections.abc import Iterator
from pathlib import Path

import pytest

from quad_mj.studies import sweeps as sw
from quad_mj.studies.executors import LocalExecutor, RayExecutor

# ray itself is imported by the tests that start it, not at collection: every pytest-xdist worker
# collects this module, and importing ray is a second of each worker's start-up (the fast tier
# deselects these tests altogether)
if importlib.util.find_spec("ray") is None:
    pytest.skip("ray is not installed (pip install 'quad-mj[ray]')", allow_module_level=True)

pytestmark = pytest.mark.ray  # starts a local Ray instance (README 'Tests': the tiers)

SPEC = {  # 1 s flights: the rows are compared, not the flights judged (the mass drop is inside them)
    "set": {"sim.duration": 1.0, "events.mass_drop.time": 0.5},
    "random": {"samples": 2, "seed": 11, "params": {"disturbance.scale": {"uniform": [0.5, 2.0]},
                                                    "disturbance.phase": {"uniform_vector": {"size": 6,
                                                                                             "range": [0, 6.28]}}}},
    "repeat_over": {"controller.name": ["gftsm_rbf", "gftsm"]},
}


def _rows(folder: Path) -> list[dict]:
    rows = sw.read_results(folder)
    return sorted(({k: v for k, v in r.items() if k != "wall_time_s"} for r in rows), key=lambda r: r["run_id"])


ENV_CHECK = {"env_vars": {"QUAD_MJ_RUNTIME_ENV_CHECK": "on the node"}}


@pytest.fixture(scope="module")
def ray_executor() -> Iterator[RayExecutor]:
    """One RayExecutor (2 workers, a runtime_env) on the local instance it starts, for the module."""
    import ray

    assert not ray.is_initialized()
    ex = RayExecutor(workers=2, runtime_env=ENV_CHECK)
    try:
        yield ex
    finally:
        ex.close()
    assert not ray.is_initialized()  # the executor shuts down the instance it started


def test_ray_executor_matches_the_local_executor(tmp_path: Path, ray_executor: RayExecutor) -> None:
    spec = sw.parse_sweep(SPEC)
    sw.run_sweep(spec, tmp_path / "local", executor=LocalExecutor(1), save_logs=True)  # (both from whole logs)
    ex = ray_executor
    assert ex.shared_filesystem and ex.workers == 2
    res = sw.execute(sw.plan(spec, tmp_path / "ray"), ex, save_logs=True)
    import ray

    assert ray.is_initialized()  # (the executor keeps its instance between batches)
    assert res.ran == 4
    local, remote = _rows(tmp_path / "local"), _rows(tmp_path / "ray")
    assert len(local) == 4 and {r["status"] for r in local} == {"completed"}
    assert local == remote
    for r in remote:
        assert (tmp_path / "ray" / "runs" / r["run_id"] / "log.npz").is_file()


def test_the_runtime_env_reaches_the_tasks(ray_executor: RayExecutor) -> None:
    import os

    assert "QUAD_MJ_RUNTIME_ENV_CHECK" not in os.environ  # the driver's own environment does not have it
    got = list(ray_executor.imap_unordered(os.getenv, ["QUAD_MJ_RUNTIME_ENV_CHECK"]))
    assert got == [("QUAD_MJ_RUNTIME_ENV_CHECK", "on the node")]


class _FakeRay:
    """Just enough of ray for RayExecutor.imap_unordered: task 'b' is stranded by a node that dies
    (its wait never returns) until it is submitted again."""

    def __init__(self) -> None:
        self.alive = {"n1": True, "n2": True}
        self.submitted: list[str] = []
        self.cancelled: list[object] = []

    class _Ref:
        def __init__(self, item: str, stuck: bool) -> None:
            self.item, self.stuck = item, stuck

    def remote(self, fn):  # noqa: ANN001, ANN201  (ray.remote(...)(fn))
        fake = self

        class _R:
            @staticmethod
            def remote(item: str) -> _FakeRay._Ref:
                first = item not in fake.submitted
                fake.submitted.append(item)
                if item == "b" and first:
                    fake.alive["n1"] = False  # the node under b's lease dies: b never starts
                return _FakeRay._Ref(item, stuck=item == "b" and first)

        return lambda num_cpus, max_retries: (lambda f: _R)

    def wait(self, refs, num_returns=1, timeout=None):  # noqa: ANN001, ANN201
        ready = [r for r in refs if not r.stuck][:num_returns]
        return ready, [r for r in refs if r not in ready]

    def get(self, ref):  # noqa: ANN001, ANN201
        return ref.item.upper()

    def cancel(self, ref, force=False):  # noqa: ANN001, ANN201
        self.cancelled.append(ref)

    def nodes(self):  # noqa: ANN201
        return [{"NodeID": k, "Alive": v} for k, v in self.alive.items()]


def test_a_task_stranded_by_a_dead_node_is_submitted_again_not_waited_for_forever():
    fake = _FakeRay()
    ex = RayExecutor.__new__(RayExecutor)
    ex._ray, ex.window, ex._remote = fake, 2, {}
    ex.STALL_S = 0.0
    fake.remote = fake.remote(None)  # type: ignore[method-assign]  (ray.remote(num_cpus=..., max_retries=...))
    from concurrent.futures import ThreadPoolExecutor

    pool = ThreadPoolExecutor(1)  # without the resubmission this would wait forever: fail instead
    try:
        out = dict(pool.submit(lambda: list(ex.imap_unordered(str.upper, ["a", "b", "c"]))).result(timeout=60))
    finally:
        pool.shutdown(wait=False)
    assert out == {"a": "A", "b": "B", "c": "C"}
    assert fake.submitted.count("b") == 2 and len(fake.cancelled) == 1
