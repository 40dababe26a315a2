"""The runners' arenas, kept for the next runner of the process.

A runner's arena (:meth:`quad_mj.sim.runner.Runner._build_arena`) is one float64 array of a few
MB per lane: numpy asks the kernel for huge pages for it, and the first touch of each 2 MB page
costs the kernel zeroing it. A sweep worker builds one runner per group, so a fresh arena per
group cost more than building the rest of the runner (14 of 37 ms per group of 8 Monte Carlo
lanes, measured here). :func:`zeros` hands out an arena no longer referenced by anything
(its runner, lanes, logs and views all gone), cleared, instead of a new one: the same zeros,
without the page faults.

Whether an array is free is read from its reference count: every view of it (a lane's log rows,
a log dict made with ``copy=False``) holds a reference to it, so it is free when only this
module holds it. At most :data:`KEEP` arrays of at most :data:`MAX_BYTES` are kept.
"""

from __future__ import annotations

import sys
import threading

import numpy as np

__all__ = ["KEEP", "MAX_BYTES", "kept", "zeros"]

KEEP = 2
"""Arrays kept for reuse (a second one: a runner built while the last one's logs are still held)."""
MAX_BYTES = 64 * 2**20
"""The largest array kept, bytes (a bigger arena is freed with its runner, as any array)."""

_KEPT: list[np.ndarray] = []
_LOCK = threading.Lock()


def _free(i: int) -> bool:
    """Whether kept array ``i`` is held by nothing but this module (its reference count: _KEPT's
    and this call's argument's; any view of it, and its runner, add theirs)."""
    return sys.getrefcount(_KEPT[i]) == 2


def zeros(n: int) -> np.ndarray:
    """(n,) float64 zeros: a kept array no one holds any longer, cleared (a view of it when it is
    longer), or a new one (kept when it is at most :data:`MAX_BYTES`)."""
    with _LOCK:
        for i in range(len(_KEPT)):
            if _KEPT[i].shape[0] >= n and _free(i):
                out = _KEPT[i][:n]
                out.fill(0.0)
                return out
        out = np.zeros(n)
        if 8 * n <= MAX_BYTES:
            if len(_KEPT) >= KEEP:  # make room: drop a free one, else keep no more
                free = [i for i in range(len(_KEPT)) if _free(i)]
                if not free:
                    return out
                del _KEPT[free[0]]
            _KEPT.append(out)
        return out


def kept() -> int:
    """Bytes of the arrays kept (free or in use)."""
    with _LOCK:
        return sum(b.nbytes for b in _KEPT)
