"""A run's log rows: the memory they need (checked before anything is allocated) and the log dict
built from them (documented in docs/formats.md)."""

from __future__ import annotations

from typing import Any

import numpy as np

from quad_mj.errors import ConfigError
from quad_mj.vehicle.airframe import (
    Airframe,
)


def available_memory() -> int | None:
    """Bytes the kernel says can be allocated without swapping (``MemAvailable`` of
    /proc/meminfo); None where that is not known."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


#: a run holds its log once in the arena, once more as the log dict, and the CSV text
#: (~17 characters per value) while it is written: about 4x the log's float64 bytes
LOG_MEMORY_FACTOR = 4


def check_memory(n_rows: int, n_cols: int, copies: int = 1) -> None:
    """Refuse a log of ``n_rows`` x ``n_cols`` float64 (times ``copies`` runs) that the
    machine cannot hold (see :data:`LOG_MEMORY_FACTOR`), before anything is allocated.

    Raises:
      ConfigError: naming sim.duration, with the size needed and the size available.
    """
    need = LOG_MEMORY_FACTOR * 8 * n_rows * n_cols * copies
    avail = available_memory()
    if avail is not None and need > avail:
        raise ConfigError(f"sim.duration: the log ({n_rows} samples x {n_cols} columns"
                          + (f" x {copies} runs" if copies > 1 else "")
                          + f") needs about {need / 2**30:.3g} GiB, more than the {avail / 2**30:.3g} GiB "
                          "available; shorten sim.duration, lower sim.physics_hz or raise sim.log_every")



def log_dict(buf: np.ndarray, cols: dict[str, slice], af: Airframe, status: str, controller: str,
             copy: bool = True) -> dict[str, Any]:
    """The documented log dict from rows ``buf`` (N, n_cols) laid out by ``cols``: copies, or
    (``copy=False``) views of ``buf``, for a caller that reduces the log before the buffer goes."""
    out: dict[str, Any] = {}
    for name, sl in cols.items():
        v = buf[:, sl].copy() if copy else buf[:, sl]
        out[name] = v[:, 0] if name in ("t", "mass") else v
    out["ctrl_range"] = np.stack([af.lo, af.hi], axis=1)
    out["actuator_names"] = np.array([r.name for r in af.rotors])
    out["status"] = status
    out["controller"] = controller
    return out


def rows_dict(rows: np.ndarray, cols: dict[str, slice]) -> dict[str, np.ndarray]:
    """Views of log rows (n, n_cols) laid out by ``cols``, by field (``t`` and ``mass`` (n,), the others (n, k))."""
    out = {}
    for name, sl in cols.items():
        v = rows[:, sl]
        out[name] = v[:, 0] if name in ("t", "mass") else v
    return out

