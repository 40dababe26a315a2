"""Where the runs of a sweep execute: local processes or a Ray cluster.

An executor maps a picklable module-level function over items and yields
``(item, result)`` pairs as they complete, in completion order; ``result`` is the
exception instead when the call itself failed (a worker process died, a result could
not be sent back). At most ``2 * workers`` calls are in flight at a time (chunked
submission), so a sweep of any size holds only a window of futures.

* :class:`LocalExecutor` uses :class:`concurrent.futures.ProcessPoolExecutor`: its workers are
  forked from a process that runs no other thread (they start with what it imported and loaded:
  no process imports quad-mj again), else started by a forkserver where available (so no worker
  inherits the parent's threads). With
  ``workers=1`` it calls the function in this process, one item after the other. The
  workers and the forkserver die with the process that started them, also when it is
  SIGKILLed (:mod:`quad_mj._lifeline`); the resource tracker then sees its pipe close and
  exits too, so nothing is left holding the caller's stdout/stderr.
* :class:`RayExecutor` starts a local Ray instance (``address=None``) or connects to a
  running cluster (``address="auto"`` or ``"ray://host:10001"``). Ray is optional:
  ``pip install 'quad-mj[ray]'``.

``shared_filesystem`` tells whether the workers see the parent's files (False for a
remote cluster: per-run logs are then sent back and written by the parent).
"""

from __future__ import annotations

import contextlib
import functools
import os
import signal
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import TYPE_CHECKING, Any, Protocol, TypeVar

from quad_mj.errors import QuadMjError

if TYPE_CHECKING:  # (imported where a pool starts: 65 ms of a sweep that flies in this process)
    import concurrent.futures as cf
    import multiprocessing

__all__ = ["MAX_WORKERS", "Executor", "LocalExecutor", "RayExecutor", "check_workers", "make_executor"]

T = TypeVar("T")
R = TypeVar("R")

#: most parallel workers an executor takes (a local pool starts up to this many processes)
MAX_WORKERS = 4096


def check_workers(workers: int | None, name: str = "--workers") -> int | None:
    """``workers`` (None: the default) if it is an integer in 1..:data:`MAX_WORKERS`.

    Raises:
      QuadMjError: one line naming ``name`` (the CLI's ``--workers``; the API's argument ``workers``)
        and the value.
    """
    if workers is None:
        return None
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= MAX_WORKERS:
        raise QuadMjError(f"{name}: must be an integer in 1..{MAX_WORKERS}, got {workers!r}")
    return workers



def _fill_window(it: Iterator[T], pending: dict[Any, T], window: int, submit: Callable[[T], Any]) -> None:
    """Submit items from ``it`` until ``window`` calls are in flight (or ``it`` is exhausted);
    ``pending`` maps each handle (future or Ray object ref) to its item."""
    while len(pending) < window:
        try:
            item = next(it)
        except StopIteration:
            return
        pending[submit(item)] = item

class Executor(Protocol):
    """What a sweep needs from an executor."""

    shared_filesystem: bool
    workers: int

    def imap_unordered(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[tuple[T, R | BaseException]]:
        """Yield ``(item, fn(item))`` (or the exception) as calls complete."""
        ...

    def close(self) -> None:
        """Release processes or the Ray connection."""
        ...


def _cpu_count() -> int:
    return max(1, os.cpu_count() or 1)


_WORKER_MODULES = ("quad_mj.studies.sweeps", "quad_mj.sim.simulation")
"""What a worker runs calls with: imported by the forkserver, or by this process before it forks."""


def _import_worker_modules() -> None:
    import importlib

    for name in _WORKER_MODULES:
        importlib.import_module(name)


def _init_worker(parent: int) -> None:
    """Worker initializer: Ctrl-C interrupts the parent only, which then shuts the pool down;
    the worker ends when the sweep's process ``parent`` ends (however it ends: a SIGKILL
    leaves no worker behind) or when its own parent (that process, or the forkserver) does."""
    from quad_mj import _lifeline

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _lifeline.die_with_parent()
    _lifeline.watch_parent(parent)


class LocalExecutor:
    """Runs calls in a pool of local worker processes (``workers=None``: os.cpu_count()).

    Args:
      workers: number of processes; 1 runs every call in this process.
      window: calls in flight at once (default ``2 * workers``).
    """

    shared_filesystem = True

    def __init__(self, workers: int | None = None, window: int | None = None) -> None:
        self.workers = _cpu_count() if workers is None else check_workers(workers)  # type: ignore[assignment]
        self.window = max(1, window or 2 * self.workers)
        self._pool: cf.ProcessPoolExecutor | None = None

    def __enter__(self) -> LocalExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def prestart(self) -> None:
        """Get the workers' start ready now (with ``workers > 1``), while this process does other work
        (reading a sweep, building its configs): a process with no other thread will fork its workers
        (:meth:`_context`), so it imports what they run now; otherwise the forkserver starts now and
        imports quad-mj beside this process. Without it, both happen when the first call is submitted."""
        if self.workers == 1:
            return
        ctx = self._context()
        if ctx.get_start_method() == "fork":
            _import_worker_modules()
        elif ctx.get_start_method() == "forkserver":
            from multiprocessing import forkserver

            forkserver.ensure_running()

    def forks_workers(self) -> bool:
        """Would the pool, started now, fork its workers from this process (:meth:`_context`), so that
        they inherit what it has loaded? (A caller can then load once, here, what every worker needs
        first: :func:`quad_mj.studies.rows.preload`.) False with ``workers=1`` (no pool) or a pool
        already running."""
        return self.workers > 1 and self._pool is None and self._context().get_start_method() == "fork"

    def _context(self) -> multiprocessing.context.BaseContext:
        """``fork`` when this process runs no other thread (nothing a child could inherit mid-way: the
        workers then start with quad-mj, the configs and the loaded airframes this process holds, and
        no process imports them again), else ``forkserver`` where there is one (its workers inherit
        no thread), else ``spawn``."""
        import multiprocessing
        import threading

        methods = multiprocessing.get_all_start_methods()
        if "fork" in methods and threading.active_count() == 1:
            return multiprocessing.get_context("fork")
        ctx = multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")
        if ctx.get_start_method() == "forkserver":
            from quad_mj import _lifeline

            # the forkserver dies with this process (it is started on first use, from this one)
            os.environ[_lifeline.ENV] = str(os.getpid())
            ctx.set_forkserver_preload(["quad_mj._lifeline", *_WORKER_MODULES])
        return ctx

    def _new_pool(self) -> cf.ProcessPoolExecutor:
        import concurrent.futures as cf
        import sys

        ctx = self._context()
        if ctx.get_start_method() == "fork":
            _import_worker_modules()
            for f in (sys.stdout, sys.stderr):  # (a forked child would write out a copy of what is buffered)
                with contextlib.suppress(OSError, ValueError, AttributeError):
                    f.flush()
        return cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx, initializer=_init_worker,
                                      initargs=(os.getpid(),))

    def imap_unordered(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[tuple[T, R | BaseException]]:
        """Yield ``(item, fn(item))`` (or the exception it raised) as calls complete."""
        if self.workers == 1:
            for item in items:
                try:
                    res: R | BaseException = fn(item)
                except Exception as e:
                    res = e
                yield item, res
            return
        import concurrent.futures as cf
        from concurrent.futures.process import BrokenProcessPool

        it = iter(items)
        pending: dict[cf.Future[R], T] = {}
        try:
            if self._pool is None:
                self._pool = self._new_pool()
            pool = self._pool
            while True:
                _fill_window(it, pending, self.window, functools.partial(pool.submit, fn))
                if not pending:
                    return
                done, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
                broken = False
                for fut in done:
                    item = pending.pop(fut)
                    try:
                        res = fut.result()
                    except BrokenProcessPool as e:
                        broken = True
                        res = BrokenProcessPool(f"a worker process died while this run was in flight ({e})")
                    except Exception as e:
                        res = e
                    yield item, res
                if broken:  # every call in flight is lost; start a fresh pool for the rest
                    for fut, item in list(pending.items()):
                        del pending[fut]
                        yield item, BrokenProcessPool("a worker process died while this run was in flight")
                    self._pool.shutdown(wait=False, cancel_futures=True)
                    self._pool = pool = self._new_pool()
        finally:
            if pending and self._pool is not None:  # interrupted: drop what has not started
                for fut in pending:
                    fut.cancel()

    def close(self) -> None:
        """Shut the pool down (cancels calls that have not started)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class RayExecutor:
    """Runs calls as Ray tasks (one CPU each).

    Args:
      address: None starts a local instance with ``workers`` CPUs (default os.cpu_count());
        otherwise ``ray.init(address=...)`` connects to that cluster.
      workers: CPUs of a local instance; for a cluster, at most this many tasks in
        flight (default: twice the cluster's CPUs).
      runtime_env: Ray's runtime environment for the tasks, e.g. ``{"pip": ["quad-mj==X.Y.Z"]}``
        to install quad-mj on nodes that lack it (docs/ray_cluster.md); None: the nodes'
        own Python environment.

    Raises:
      QuadMjError: ray is not installed, or the cluster cannot be reached.
    """

    def __init__(self, address: str | None = None, workers: int | None = None,
                 runtime_env: dict[str, Any] | None = None) -> None:
        try:
            import ray
        except ImportError:
            raise QuadMjError("ray is not installed: pip install 'quad-mj[ray]'") from None
        check_workers(workers)
        self._ray = ray
        self.address = address
        self.shared_filesystem = address is None
        self._started = False
        if not ray.is_initialized():
            try:
                env = {} if runtime_env is None else {"runtime_env": runtime_env}
                if address is None:
                    ray.init(num_cpus=workers or _cpu_count(), include_dashboard=False, log_to_driver=False, **env)
                else:
                    ray.init(address=address, log_to_driver=False, **env)
            except Exception as e:
                where = "start a local Ray instance" if address is None else f"connect to Ray at {address}"
                raise QuadMjError(f"--executor ray: cannot {where}: {type(e).__name__}: {e}") from None
            self._started = True
        cpus = int(ray.cluster_resources().get("CPU", 1)) or 1
        self.workers = workers or cpus
        self.window = 2 * self.workers
        self._remote: dict[Callable[..., Any], Any] = {}

    def __enter__(self) -> RayExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def imap_unordered(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[tuple[T, R | BaseException]]:
        """Yield ``(item, fn(item))`` (or the task's exception) as Ray tasks complete."""
        ray = self._ray
        remote = self._remote.get(fn)
        if remote is None:
            remote = self._remote[fn] = ray.remote(num_cpus=1, max_retries=0)(fn)
        it = iter(items)
        pending: dict[Any, T] = {}
        nodes = self._alive_nodes()
        try:
            while True:
                _fill_window(it, pending, self.window, remote.remote)
                if not pending:
                    return
                ready, _ = ray.wait(list(pending), num_returns=1, timeout=self.STALL_S)
                if not ready:  # nothing finished for a while: did a node die under tasks never started?
                    now = self._alive_nodes()
                    if nodes - now:
                        self._resubmit(pending, remote)
                    nodes = now
                    continue
                for ref in ready:
                    item = pending.pop(ref)
                    try:
                        res: R | BaseException = ray.get(ref)
                    except Exception as e:
                        cause = getattr(e, "cause", None)
                        res = cause if isinstance(cause, BaseException) else e
                    yield item, res
        finally:
            for ref in pending:
                try:
                    ray.cancel(ref)
                except Exception:  # noqa: BLE001 (best effort on interrupt)
                    pass

    STALL_S = 10.0
    """Seconds without a finished task after which the executor looks for dead nodes."""

    def _alive_nodes(self) -> set[str]:
        try:
            return {n["NodeID"] for n in self._ray.nodes() if n.get("Alive")}
        except Exception:  # noqa: BLE001 (the GCS itself unreachable: nothing to compare)
            return set()

    def _resubmit(self, pending: dict[Any, Any], remote: Any) -> None:
        """A node died and no task has finished since: Ray can leave a task whose lease was on its
        way to that node pending forever (seen with Ray 2.61 when a node dies between two tasks).
        A task that was running there fails by itself with NODE_DIED (recorded as an error row);
        the ones still pending were never started, so they are cancelled and submitted again (the
        runs are deterministic: a run that did start elsewhere gives the same row)."""
        ray = self._ray
        for ref, item in list(pending.items()):
            ready, _ = ray.wait([ref], timeout=0)
            if ready:
                continue
            try:
                ray.cancel(ref, force=True)
            except Exception:  # noqa: BLE001 (best effort: the new task is what counts)
                pass
            del pending[ref]
            pending[remote.remote(item)] = item

    def close(self) -> None:
        """Shut down the Ray instance if this executor started it."""
        if self._started:
            self._ray.shutdown()
            self._started = False


SMALL_SWEEP_STEPS = 250_000
"""Physics steps in all (runs x duration x physics rate) under which a local sweep given no
``--workers`` flies in its own process: starting worker processes (each imports quad-mj and numba,
about 2 s on this project's 2-core machines) takes longer than flying that many steps here
(about 15 us a step: 250,000 are under 4 s, of which two workers would save at most half)."""


def local_workers(runs: Sequence[Any] | None, workers: int | None) -> int | None:
    """``workers`` for a local sweep of ``runs`` (RunSpecs): as given; when not given, 1 (this
    process) for a sweep under :data:`SMALL_SWEEP_STEPS` physics steps, else None (one per CPU)."""
    if workers is not None or runs is None:
        return workers
    steps = sum(r.physics_steps() for r in runs)
    return 1 if steps < SMALL_SWEEP_STEPS else None


def make_executor(kind: str = "local", *, workers: int | None = None, address: str | None = None,
                  runs: Sequence[Any] | None = None) -> Executor:
    """``local`` or ``ray`` (see the classes). ``runs``: the RunSpecs a local executor given no
    ``workers`` will fly (:func:`local_workers`: a small sweep flies in this process).

    Raises:
      QuadMjError: unknown kind, ``address`` with local, ray missing, ``workers`` not in 1..MAX_WORKERS.
    """
    check_workers(workers)
    if kind == "local":
        if address is not None:
            raise QuadMjError("--address: only with --executor ray")
        return LocalExecutor(local_workers(runs, workers))
    if kind == "ray":
        return RayExecutor(address, workers)
    raise QuadMjError(f"--executor: unknown executor '{kind}' (local, ray)")
