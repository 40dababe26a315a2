"""First-run notices: what quad-mj is about to compile, and roughly for how long.

Light on purpose (no numpy, MuJoCo or numba): the command line listens before it knows
whether a command compiles. The runner announces a compile only when its step is not in
the cache folder's index (:func:`quad_mj.sim.stepgen.compiled`), i.e. on the first run of that
combination of controllers and effects on a machine (or after quad-mj's sources changed).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator

__all__ = ["listen", "announce", "estimate"]

_LISTENERS: list[Callable[[str], None]] = []

#: cold-compile seconds on a quiet 2-core machine: the step and the native callback around it,
#: each built-in controller kernel, each effect, a user kernel. From the per-step compile times of
#: docs/speed.md (measured under load) scaled by main's cold first run there against quiet
#: (131 s against 65 s): rough on purpose, the line says "about".
BASE_S, KIND_S, DRAG_S, SENSORS_S = 14.0, {0: 16.0, 1: 9.0, 2: 6.0}, 6.0, 6.0
USER_S = 6.0


@contextlib.contextmanager
def listen(fn: Callable[[str], None]) -> Iterator[None]:
    """Call ``fn(message)`` for every notice announced inside the ``with`` block."""
    _LISTENERS.append(fn)
    try:
        yield
    finally:
        _LISTENERS.remove(fn)


def announce(message: str) -> None:
    """Give ``message`` to every listener (nothing happens without one)."""
    for fn in list(_LISTENERS):
        fn(message)


def estimate(kinds: list[int], n_user: int, drag: bool, sensors: bool) -> float:
    """Rough cold-compile seconds of a step with built-in kinds ``kinds``, ``n_user`` user kernels, the effects."""
    return (BASE_S + sum(KIND_S.get(k, USER_S) for k in kinds) + USER_S * n_user + DRAG_S * drag
            + SENSORS_S * sensors)
