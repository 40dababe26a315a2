"""One vehicle's realistic-plant effects, ready for the closed loop's compiled step (a lane).

:class:`Effects` gathers, for one run, the wind (:mod:`quad_mj.plant.wind`), the drag in it
(:mod:`quad_mj.plant.drag`) and the measurement model (:mod:`quad_mj.plant.sensors`) into

* one flat float64 block (the lane's effects workspace, :attr:`Effects.block`), and
* per chunk of physics steps, the chunk's rows: the air velocity at every step
  (:attr:`Effects.wind_rows`, (K, 3) world m/s, flat) and the sensors' standard normals at
  every control tick (:attr:`Effects.noise`, 15 per tick), drawn outside the compiled loop;

and the closed loop calls, per physics step and lane, two compiled kernels around the
controller:

* :func:`effects_loads` every physics step, after the plant's own loads (disturbances,
  gyroscopic torque) are written: ADDS the drag to ``xfrc_applied``;
* on a control tick, after the state is read and checked: :func:`effects_sense` keeps the
  true state in the block and replaces the state slot by what the controller sees; after
  the controller and mixer, :func:`effects_unsense` puts the true state back (the log and the
  divergence checks see the plant, not the sensors).

Everything random comes from ``sim.seed`` through two independent streams (one for the
wind, one for the sensors: switching sensor noise on does not change the wind a run
flies in), drawn chunk by chunk in order, so the bits do not depend on the chunk
lengths. With every effect off, :attr:`Effects.enabled` is False and the closed loop need
not call anything (the paper scenario stays bit-identical).

Block layout (offsets from the lane's ``eo``): 0 drag on, 1 sensors on, 2 the sensor
block's offset, 3 the drag block's offset, 4..9 the drag kernel's scratch, 10..29 the true
state stash (:data:`TRUE`), then the drag parameters (:func:`quad_mj.plant.drag.drag_params`) and
the sensor block (:func:`quad_mj.plant.sensors.sensors_size`).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from quad_mj.errors import ConfigError
from quad_mj.jit import njit
from quad_mj.plant.drag import drag_loads, drag_params
from quad_mj.plant.sensors import Sensors, sense_lane
from quad_mj.plant.wind import GustCfg, Wind

if TYPE_CHECKING:
    from quad_mj.config import Config

__all__ = ["Effects", "effects_loads", "effects_sense", "effects_unsense", "no_loads", "no_sense", "no_unsense",
           "TRUE", "EH", "NOISE_PER_TICK", "uses_native_fluid", "disable_native_fluid"]

TRUE, EH = 10, 30
"""Start of the true-state stash (20 slots) and length of the block's header."""
NOISE_PER_TICK = 15
"""Standard normals a control tick of the sensors consumes (position, velocity, angles, gyro, bias steps)."""


def uses_native_fluid(model: mujoco.MjModel) -> bool:
    """Does the MJCF switch on MuJoCo's own fluid force (``opt.density`` or ``opt.viscosity`` > 0,
    as Menagerie's X2 does)?"""
    return bool(model.opt.density > 0 or model.opt.viscosity > 0)


def disable_native_fluid(model: mujoco.MjModel) -> None:
    """In place: MuJoCo's own fluid force off (density, viscosity, wind 0), for runs with ``drag.body``
    on, whose kernel applies the same model with each vehicle's own wind (it would count twice)."""
    model.opt.density = 0.0
    model.opt.viscosity = 0.0
    model.opt.wind[:] = 0.0


class Effects:
    """The wind, drag and sensors of one run (see the module docstring).

    Args:
      cfg: the run's :class:`~quad_mj.config.Config`.
      model: the compiled model (after any CoM offset: the drag acts about the true CoM).
      body: the vehicle's free body id in ``model``.
      source: the model's file, for error messages.

    Raises:
      ModelError: drag asked of an airframe that lacks what it needs (names the file).
    """

    def __init__(self, cfg: Config, model: mujoco.MjModel, body: int, source: str = "<model>") -> None:
        self.cfg = cfg
        sc = cfg.sim
        self.dt = 1.0 / sc.physics_hz
        self.substeps = sc.substeps
        self.drag_on = cfg.drag.enabled
        # with drag on the air is always a Wind (calm: zero rows, no draws), so a gust can join mid-run
        airy, sensing = cfg.wind.enabled or self.drag_on, cfg.sensors.enabled
        # (numpy.random imported only for a run that draws: 20 ms of an effect-free run's start)
        wind_ss, sensor_ss = np.random.SeedSequence(sc.seed).spawn(2) if airy or sensing else (None, None)
        self.wind = Wind(cfg.wind, self.dt, np.random.default_rng(wind_ss)) if airy else None
        self.sensors = (Sensors(cfg.sensors, self.substeps * self.dt, np.random.default_rng(sensor_ss))
                        if sensing else None)
        P = drag_params(model, body, cfg.drag, source) if self.drag_on else np.zeros(0)
        ns = self.sensors.block_size if self.sensors is not None else 0
        self.block = np.zeros(EH + P.size + ns)
        """The lane's effects block (its layout: the module docstring)."""
        b = self.block
        b[0], b[1], b[2], b[3] = float(self.drag_on), float(self.sensors is not None), EH + P.size, EH
        b[EH : EH + P.size] = P
        self.wind_rows = np.zeros(0)
        """The chunk's air velocity, flat (K * 3,): row k (3 k..3 k + 3) at the chunk's physics step k."""
        self.noise = np.zeros(0)
        """The chunk's sensor normals, flat: NOISE_PER_TICK per control tick of the chunk, in order."""
        self.reset()

    def bind(self, W: np.ndarray, eo: int) -> None:
        """Move the block into W[eo:eo+size] (the runner's arena) and work there from now on."""
        n = self.block.size
        W[eo : eo + n] = self.block
        self.block = W[eo : eo + n]

    @property
    def enabled(self) -> bool:
        """Is any effect on (else the closed loop need call nothing)?"""
        return self.drag_on or self.sensors is not None

    @property
    def sensing(self) -> bool:
        return self.sensors is not None

    def reset(self) -> None:
        """Back to t = 0: the same seed's first draws again (turbulence state, gyro turn-on bias)."""
        sc = self.cfg.sim
        if self.wind is None and self.sensors is None:
            return
        wind_ss, sensor_ss = np.random.SeedSequence(sc.seed).spawn(2)
        if self.wind is not None:
            self.wind.rng = np.random.default_rng(wind_ss)
            self.wind.reset()
        if self.sensors is not None:
            self.sensors.rng = np.random.default_rng(sensor_ss)
            self.sensors.reset()
            self.sensors.fill_block(self.block, int(self.block[2]))

    def prepare(self, k0: int, k1: int) -> None:
        """The rows of physics steps [k0, k1) (the chunk after the previous one: steps come in order):
        :attr:`wind_rows` (zero air when calm; none without drag) and :attr:`noise` for the chunk's
        control ticks."""
        K = k1 - k0
        if self.drag_on:  # (the air acts only through drag: no rows without it)
            rows = np.zeros((K, 3))
            if self.wind is not None:
                self.wind.fill(rows)
            self.wind_rows = rows.reshape(-1)
        if self.sensors is not None:
            sub = self.substeps
            n_ticks = len(range(-(-k0 // sub) * sub, k1, sub))
            self.noise = self.sensors.draw(n_ticks)

    def add_gust(self, gust: GustCfg, now: float) -> Config:
        """The run's config with ``gust`` appended to ``wind.gusts``, flown from the next chunk on.

        now: the run's time, s; the gust must not start before it. Gusts draw no random
        numbers and the wind is sampled chunk by chunk, so from then on the run flies exactly
        as one configured with this gust from the start.

        Raises:
          ConfigError: an invalid gust (names the field), one starting before ``now``, or drag
            off (the air acts on the vehicle only through drag).
        """
        key = f"wind.gusts[{len(self.cfg.wind.gusts)}]"
        gust.validate(key)
        if not self.drag_on or self.wind is None:
            raise ConfigError(f"{key}: the air acts on the vehicle only through drag: a gust needs drag.rotor "
                              "and/or drag.body on from the start of the run (docs/robustness.md)")
        if gust.time < now:
            raise ConfigError(f"{key}.time: {gust.time:g} s is before the run's time now ({now:g} s)")
        wind = dataclasses.replace(self.cfg.wind, gusts=[*self.cfg.wind.gusts, gust])
        self.cfg = dataclasses.replace(self.cfg, wind=wind)
        self.wind.cfg = wind
        return self.cfg

    def air_velocity(self, k: int) -> np.ndarray:
        """(3,) the air velocity at the chunk's physics step k, world m/s (a copy; for viewers and logs)."""
        return self.wind_rows[3 * k : 3 * k + 3].copy()


@njit
def effects_loads(qvel: np.ndarray, va: int, xmat: np.ndarray, xa: int, wind: np.ndarray, wo: int, afrc: np.ndarray,
               ca: int, E: np.ndarray, eo: int, xfrc: np.ndarray, fa: int) -> None:
    """Every physics step: ADD the lane's drag (body and rotor, in the air velocity wind[wo:wo+3]) to
    xfrc[fa:fa+6], after the plant's own loads are written there. Nothing when drag is off.

    Arguments as :func:`quad_mj.plant.drag.drag_loads`; E[eo:]: the lane's effects block.
    """
    if E[eo] != 0.0:
        drag_loads(qvel, va, xmat, xa, wind, wo, afrc, ca, E, eo + int(E[eo + 3]), E, eo + 4, xfrc, fa)


@njit
def effects_sense(SW: np.ndarray, so: int, E: np.ndarray, eo: int, noise: np.ndarray, no: int, tick: int) -> None:
    """On a control tick, after the true state SW[so:so+20] is read and checked: keep it in the block's
    stash and put what the controller sees in its place (noise[no:no+15]: this tick's normals; tick:
    the run's control tick index from 0). Nothing when the sensors are off."""
    if E[eo + 1] == 0.0:
        return
    t = eo + TRUE
    for i in range(20):
        E[t + i] = SW[so + i]
    sense_lane(E, t, E, eo + int(E[eo + 2]), noise, no, tick, SW, so)


@njit
def effects_unsense(SW: np.ndarray, so: int, E: np.ndarray, eo: int) -> None:
    """After the controller and the mixer: the true state back into SW[so:so+20] (for the log and the
    checks). Nothing when the sensors are off."""
    if E[eo + 1] == 0.0:
        return
    t = eo + TRUE
    for i in range(20):
        SW[so + i] = E[t + i]


# The stand-ins the generated step (quad_mj.sim.stepgen) calls for an effect no lane of the run has on:
# nothing to do and nothing to compile (the drag and sensor kernels are not reached).

@njit(inline=True)
def no_loads(qvel: np.ndarray, va: int, xmat: np.ndarray, xa: int, wind: np.ndarray, wo: int, afrc: np.ndarray,
             ca: int, E: np.ndarray, eo: int, xfrc: np.ndarray, fa: int) -> None:
    """:func:`effects_loads` of a run whose lanes all have drag off."""


@njit(inline=True)
def no_sense(SW: np.ndarray, so: int, E: np.ndarray, eo: int, noise: np.ndarray, no: int, tick: int) -> None:
    """:func:`effects_sense` of a run whose lanes all have the sensors off."""


@njit(inline=True)
def no_unsense(SW: np.ndarray, so: int, E: np.ndarray, eo: int) -> None:
    """:func:`effects_unsense` of a run whose lanes all have the sensors off."""
