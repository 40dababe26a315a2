"""One vehicle, one controller, one reference: the paper's closed loop.

:class:`Simulation` is the :class:`~quad_mj.sim.runner.Runner` of one lane, with the lane's
pieces (controller, reference, airframe, log) at hand: ``Simulation(cfg).run()`` flies a
config and returns its log, ``step(n)`` advances it for viewers and notebooks and raises
:class:`~quad_mj.errors.DivergenceError` when the vehicle diverges (the log up to then is
kept and ``status`` names the time and the quantity). See :mod:`quad_mj.sim.runner` for the
callback, the compiled step and the events.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from quad_mj.config import Config
from quad_mj.controllers.base import Controller
from quad_mj.errors import DivergenceError
from quad_mj.plant.wind import GustCfg
from quad_mj.sim.callback import control_callback
from quad_mj.sim.load import LoadedVehicle
from quad_mj.sim.logbuf import available_memory, check_memory, log_dict
from quad_mj.sim.runner import Runner
from quad_mj.types import RefSample, State

__all__ = ["Simulation", "control_callback", "log_dict", "check_memory", "available_memory"]


class Simulation(Runner):
    """The runner of one lane (see the module docstring).

    Args:
      cfg: the run's :class:`~quad_mj.config.Config`.
      controller: a controller instance to use instead of ``cfg.controller.name``.
      native: False: call the compiled step from a Python callback even where MuJoCo could call
        it natively (:attr:`quad_mj.sim.runner.Runner.native`; same numbers).

    Raises:
      ConfigError, ModelError: bad config or airframe.
    """

    def __init__(self, cfg: Config, controller: Controller | None = None, *, native: bool | None = None,
                 vehicle: LoadedVehicle | None = None) -> None:
        self.cfg = cfg
        super().__init__([cfg], [controller], native=native, vehicle=vehicle)
        lane = self.lane = self.lanes[0]
        self.cfg = lane.cfg  # lifted off the floor (sim.floor_lift), else cfg itself
        self.controller: Controller = lane.controller
        self.reference = lane.reference
        self.disturbance = lane.disturbance
        self.mixer = lane.mixer
        self.state: State = lane.state
        self.ref: RefSample = lane.ref
        self._buf = lane.buf

    # ---- the lane's state --------------------------------------------------------------
    @property
    def status(self) -> str:
        """'running', 'completed', 'diverged at t=... s: <reason> (...)' or 'failed at ...'."""
        return self.lane.status

    @status.setter
    def status(self, value: str) -> None:
        self.lane.status = value

    @property
    def mass(self) -> float:
        """The plant's true mass now (the vehicle's subtree), kg."""
        return self.lane.mass

    @property
    def mj_warnings(self) -> int:
        """MuJoCo warnings raised while this run stepped (the first one ends the run)."""
        return self.lane.mj_warnings

    @property
    def n_logged(self) -> int:
        """Log rows written so far."""
        return self.lane.n_logged

    @property
    def compiled(self) -> bool:
        """True when the compiled step runs the controller (else its Python ``update``)."""
        return self.lane.compiled

    def drop_mass(self, fraction: float | None = None) -> None:
        """Remove ``fraction`` of the vehicle's mass now (:meth:`quad_mj.sim.lane.Lane.drop_mass`)."""
        self.lane.drop_mass(fraction)

    def add_gust(self, gust: GustCfg) -> None:
        """Add a discrete gust now, without a restart (:meth:`quad_mj.sim.lane.Lane.add_gust`):
        ``cfg`` becomes a copy with the gust in ``wind.gusts`` and the run flies on exactly as one
        configured with it from the start.

        Raises:
          ConfigError: an invalid gust, one starting before :attr:`time`, or drag off.
        """
        self.lane.add_gust(gust)
        self.cfg = self.lane.cfg

    def air_velocity(self) -> np.ndarray:
        """(3,) the air velocity at the vehicle over the last physics step, world frame, m/s
        (:meth:`quad_mj.sim.lane.Lane.air_velocity`: mean wind before the first step, zeros without drag)."""
        return self.lane.air_velocity()

    def divergence_reason(self, code: int) -> str:
        """The quantity behind a divergence code, in words."""
        return self.lane.divergence_reason(code)

    # ---- stepping ----------------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        """Advance up to ``n`` physics steps (fewer at the end of the run).

        Raises:
          DivergenceError: the state diverged; ``status`` says when and why, and the
            log holds every sample up to then.
        """
        if self.status != "running":
            return
        self.advance(n)
        if self.lane.reason is not None:
            raise DivergenceError(self.status, self.lane.reason[1])

    def run(self, progress: Callable[[float], None] | None = None, chunk: int = 2000) -> dict[str, Any]:
        """Run to the configured duration (or divergence); return the log.

        progress: called with the fraction done after each chunk of physics steps.
        """
        while not self.done:
            try:
                self.step(chunk)
            except DivergenceError:
                break
            if progress is not None:
                progress(self.step_index / self.n_steps)
        return self.log()

    # ---- results -----------------------------------------------------------------------
    def log_rows(self, idx: slice | np.ndarray, keys: tuple[str, ...] | None = None) -> dict[str, np.ndarray]:
        """Logged samples ``idx`` (below ``n_logged``) of the named fields, without copying the
        whole log (views for a slice): for viewers that poll the log while it grows.

        keys: log field names (default: every per-sample field); shapes as in :meth:`log`.
        """
        return self.lane.log_rows(idx, keys)

    def log(self) -> dict[str, Any]:
        """The log so far as the documented dict of arrays (copies)."""
        return self.lane.log()

    def vehicle_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """((3,) position m, (4,) wxyz quaternion) of the vehicle body now (copies)."""
        b = self.lane.body
        return self.data.xpos[b].copy(), self.data.xquat[b].copy()
