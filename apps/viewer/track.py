"""One flying vehicle of the viewer (:class:`Track`), and how the viewer polls its Simulation.

A :class:`Track` pairs a :class:`~quad_mj.sim.simulation.Simulation` with its scene handles and
the samples taken from its log (trail points, newest position, metrics). The viewer uses
only the Simulation's public API: while the flight goes on it reads the log through
:func:`log_rows` (the log while it grows) and the physics clock as ``sim.step_index``
(physics steps since the reset).
"""

from __future__ import annotations

import collections
from typing import Any

import numpy as np

from quad_mj.sim.simulation import Simulation

__all__ = ["SAMPLE_DT", "LOG_KEYS", "Track", "rgb", "log_rows"]

SAMPLE_DT = 0.02
"""Sim time between trail and plot samples, s (50 Hz of sim time at any speed)."""

LOG_KEYS = ("t", "pos", "pos_ref", "att", "att_ref", "thrust")
"""The log fields the viewer draws, plots and measures."""


def rgb(color: str) -> tuple[int, int, int]:
    """'#rrggbb' -> (r, g, b) 0..255."""
    c = color.lstrip("#")
    return int(c[0:2], 16), int(c[2:4], 16), int(c[4:6], 16)


def log_rows(sim: Simulation, idx: np.ndarray | slice) -> dict[str, np.ndarray]:
    """Rows ``idx`` (below ``sim.n_logged``) of the log's :data:`LOG_KEYS` (views for a slice;
    ``Simulation.log()`` copies the whole log, too slow 40 times a second)."""
    return sim.log_rows(idx, LOG_KEYS)


class Track:
    """Scene handles and sample buffers of one flying vehicle.

    Args:
      index: the vehicle's number (its scene paths are ``/vehicles/<index>``, ``/trails/<index>``).
      sim: the Simulation it flies.
      color: '#rrggbb' of its trail (and its plot lines in side-by-side mode).
      label: its name in the plots and the read-out table.
    """

    def __init__(self, index: int, sim: Simulation, color: str, label: str) -> None:
        self.index = index
        self.sim = sim
        self.color = color
        self.label = label
        self.rgb = rgb(color)
        self.frame: Any = None
        self.arrows: Any = None
        self.head: Any = None
        self.chunks: collections.deque[tuple[Any, int]] = collections.deque()  # (handle, n points)
        self.n_trail = 0
        self.pending: list[np.ndarray] = []
        self.metrics: dict[str, Any] = {}
        self.last: np.ndarray | None = None  # last committed trail point
        self.tip: np.ndarray | None = None  # newest logged position, m
        self.ref: np.ndarray | None = None  # newest logged reference position, m
        self.col0 = 0  # first plot-buffer column of this vehicle
        self.thrust_ids: list[int] = []  # actuators with a thrust axis (arrows)
        self.arrow_scale = 0.0  # m of arrow per unit command

    def clear_samples(self) -> None:
        """Forget the trail points, the newest position and reference and the metrics (after a reset)."""
        self.n_trail = 0
        self.pending = []
        self.last = None
        self.tip = None
        self.metrics = {}
        self.ref = None
