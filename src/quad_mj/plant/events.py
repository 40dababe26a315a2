"""Timed events that change the plant during a run; the paper's is a 30 % mass drop.

Changing ``model.body_mass`` alone is not enough in MuJoCo: derived constants keep the
old mass in part (measured: after a 30 % drop at hover thrust, 2.94 m/s^2 upward
instead of 0.3/0.7 g = 4.20). :func:`set_body_mass` therefore calls
``mujoco.mj_setConst``, which also resets ``qpos`` to ``qpos0`` (a second trap,
measured here), so the integration state is saved and restored around it.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from quad_mj.cfgbase import check

__all__ = ["MassDropCfg", "EventsCfg", "set_body_mass"]


@dataclasses.dataclass
class MassDropCfg:
    """A sudden loss of mass (a payload released at the CoM: inertia unchanged by default)."""

    enabled: bool = True
    time: float = 7.0
    """When, s (the paper: 7 s)."""
    fraction: float = 0.3
    """Fraction of the mass lost (the paper: 0.3)."""
    scale_inertia: bool = False
    """Scale the inertia with the mass too (a uniformly lighter airframe)."""

    def validate(self, path: str) -> None:
        check(self.time >= 0, f"{path}.time", f"must be >= 0, got {self.time}")
        check(0 <= self.fraction < 1, f"{path}.fraction", f"must be in [0, 1), got {self.fraction}")

    @property
    def drop_time(self) -> float | None:
        """When the mass changes, s; None if the drop is disabled or loses nothing."""
        return self.time if self.enabled and self.fraction > 0 else None


@dataclasses.dataclass
class EventsCfg:
    """Timed events."""

    mass_drop: MassDropCfg = dataclasses.field(default_factory=MassDropCfg)


_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def set_body_mass(model: mujoco.MjModel, data: mujoco.MjData, body: int, mass: float,
                  inertia: np.ndarray | None = None) -> None:
    """Set one body's mass (kg) and optionally its principal inertia (3,), consistently.

    Recomputes MuJoCo's derived constants (``mj_setConst``) and restores the
    integration state it clobbers. Call it between steps, never from the control
    callback; the next ``mj_step`` recomputes every derived quantity.
    """
    state = np.empty(mujoco.mj_stateSize(model, _STATE))
    mujoco.mj_getState(model, data, state, _STATE)
    model.body_mass[body] = mass
    if inertia is not None:
        model.body_inertia[body] = inertia
    mujoco.mj_setConst(model, data)
    mujoco.mj_setState(model, data, state, _STATE)
