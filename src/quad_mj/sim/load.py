"""The vehicle a run flies, loaded once: its MJCF compiled with the config's time base, integrator
and scaling, and the airframe derived from it (the flyability checks and the runner share one
:class:`LoadedVehicle`); its start raised off a floor and its motors spun up."""

from __future__ import annotations

import copy
import dataclasses
import functools
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import mujoco

from quad_mj.paths import resolve_model
from quad_mj.vehicle.airframe import Airframe, airframe_from_model, scale_model
from quad_mj.vehicle.groups import floor_lift
from quad_mj.vehicle.mjcf import load_model

if TYPE_CHECKING:
    from quad_mj.config import Config

INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}



def spin_up(m: mujoco.MjModel, d: mujoco.MjData, ca: int, nu: int) -> None:
    """Start every lagged motor among actuators [ca, ca+nu) at its command in d.ctrl: the vehicle
    starts hovering with its motors spun up, not from a standstill (d.act = the command)."""
    for a in range(ca, ca + nu):
        adr = int(m.actuator_actadr[a])
        if adr >= 0:
            d.act[adr] = d.ctrl[a]


def lifted(m: mujoco.MjModel, af: Airframe, cfg: Config) -> Config:
    """``cfg``, or with ``sim.floor_lift`` and a start that touches the world (a floor), a copy
    whose start and trajectory (``trajectory.offset``) are raised by :func:`quad_mj.vehicle.groups.floor_lift`.

    Raises:
      ConfigError: naming sim.floor_lift, when no height up to 100 m clears the start.
    """
    if not cfg.sim.floor_lift:
        return cfg
    root = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, af.body_name)
    dz = floor_lift(m, root, cfg.sim.initial_position, cfg.sim.initial_yaw, cfg.sim.floor_clearance)
    if dz == 0.0:
        return cfg
    out = copy.deepcopy(cfg)
    out.sim.initial_position[2] += dz
    out.trajectory.offset[2] += dz
    return out


class VehicleKey(NamedTuple):
    """The config values a vehicle is loaded with (:func:`vehicle_key`)."""

    path: str
    body: str
    thrust_scale: float
    inertia_scale: float
    physics_hz: float
    integrator: str
    motor_tau: float
    motor_dyntype: str


def vehicle_key(cfg: Config) -> VehicleKey:
    """The config values a vehicle is loaded with: configs with equal keys fly the same model."""
    return VehicleKey(cfg.model.path, cfg.model.body, cfg.model.thrust_scale, cfg.model.inertia_scale,
                      cfg.sim.physics_hz, cfg.sim.integrator, cfg.plant.motor_tau, cfg.plant.motor_dyntype)


@dataclasses.dataclass(frozen=True)
class LoadedVehicle:
    """One compiled airframe: ``model`` (timestep 1/physics_hz, the config's integrator, thrust and
    inertia scaled) and ``airframe`` derived from it. A runner flies a copy of ``model``: the one
    here is never stepped or changed."""

    path: Path
    """The resolved MJCF file."""
    model: mujoco.MjModel
    airframe: Airframe
    key: VehicleKey
    """:func:`vehicle_key` of the config it was loaded for."""

    def fits(self, cfg: Config) -> bool:
        """True when ``cfg`` flies this vehicle (its :func:`vehicle_key` is this one's)."""
        return vehicle_key(cfg) == self.key


def load_vehicle(cfg: Config) -> LoadedVehicle:
    """Resolve ``cfg.model.path``, compile it with the config's motors, time base, integrator and
    scaling, and derive its airframe: the one load of a run. Loaded once per process for each
    :func:`vehicle_key`, resolved file and modification time (at most 8 kept, the least recently used
    dropped first): a sweep's worker flies many groups of one airframe, which is then derived once;
    the :class:`LoadedVehicle` is shared, each runner flies a copy of its model.

    Raises:
      ConfigError: no such model. ModelError: an MJCF quad-mj cannot fly (named element).
    """
    path = resolve_model(cfg.model.path)
    return _loaded(vehicle_key(cfg), path, path.stat().st_mtime_ns)


@functools.lru_cache(maxsize=8)
def _loaded(key: VehicleKey, path: Path, mtime_ns: int) -> LoadedVehicle:
    """:func:`load_vehicle` of the file ``path`` as modified at ``mtime_ns`` (part of the cache's key)."""
    m = load_model(path, key.motor_tau, key.motor_dyntype)
    m.opt.timestep = 1.0 / key.physics_hz
    if key.integrator != "model":
        m.opt.integrator = INTEGRATORS[key.integrator]
    scale_model(m, key.thrust_scale, key.inertia_scale)
    return LoadedVehicle(path, m, airframe_from_model(m, str(path), key.body), key)
