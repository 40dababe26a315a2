"""The Gymnasium environment: one vehicle, one task, one of three action spaces.

The environment steps today's closed loop (:class:`quad_mj.sim.simulation.Simulation`) through
its public interface only: it builds a ``Simulation(cfg, controller=...)`` per episode from
the episode's config (:mod:`quad_mj.gym.tasks`), injects the action through a
:class:`~quad_mj.controllers.base.Controller` whose ``update`` turns the current action into
the wrench (:mod:`quad_mj.gym.kernels`), advances it with ``step(n)`` and reads the vehicle's
state from the simulation's ``data`` and ``airframe`` after the step. One env step is
``control_ticks`` control ticks (default 1: one tick at ``sim.control_hz``); the action is
held over them (the rate loop of ``thrust_rates`` runs every tick).

Divergence (the simulation's ``DivergenceError``: non-finite state, a MuJoCo warning) or
leaving the episode's box terminates the episode, with the reason in ``info["status"]``;
the episode's time limit truncates it. Rewards, observations and the tasks' numbers:
``docs/gym.md``.
"""

from __future__ import annotations

import math
import numbers
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from quad_mj.config import Config, ControllerCfg, load_config
from quad_mj.controllers.base import Controller
from quad_mj.errors import ConfigError, DivergenceError
from quad_mj.gym import kernels as K
from quad_mj.gym.tasks import (
    TASKS,
    Episode,
    TaskOptions,
    check_choice,
    check_mapping,
    check_number,
    check_numbers,
    draw_episode,
)
from quad_mj.paths import resolve_model
from quad_mj.plant.sensors import PRESETS, Sensors, SensorsCfg, sense_tick
from quad_mj.references import make_reference
from quad_mj.sim.simulation import Simulation
from quad_mj.types import State
from quad_mj.vehicle.airframe import Airframe

__all__ = ["QuadEnv", "ACTION_SPACES", "ATTITUDES", "REWARD_DEFAULTS", "DEFAULT_RATE_GAINS"]

ACTION_SPACES = ("rotors", "thrust_torque", "thrust_rates")
ATTITUDES = ("matrix", "quaternion")
REWARD_DEFAULTS: dict[str, float] = {"alive": 1.0, "pos": 1.0, "vel": 0.1, "yaw": 0.1, "rate": 0.02, "daction": 0.0}
"""Reward weights (docs/gym.md):
r = dt (alive - pos |e_p| - vel |e_v| - yaw |e_yaw| - rate |w|) - daction |a - a_prev|^2."""
DEFAULT_RATE_GAINS: dict[str, tuple[float, float, float]] = {
    "p": (60.0, 60.0, 30.0), "i": (35.0, 35.0, 5.6), "i_limit": (10.0, 10.0, 5.0),
    "max_rate_deg": (500.0, 500.0, 200.0)}
"""The thrust_rates loop (acceleration units: P 1/s, I 1/s^2, its bound rad/s^2; rate limits deg/s): the
pid baseline's I and bounds without its D term, P and roll/pitch limits raised from PX4's (26, 26, 11.2 and
220 deg/s) so that every built-in expert flies through the loop (docs/gym.md: at PX4's values GFTSM-RBF
limit-cycles in hover)."""
_MODES = {"rotors": K.ROTORS, "thrust_torque": K.THRUST_TORQUE, "thrust_rates": K.THRUST_RATES}
_CHUNK = 1024  # sensor-noise ticks drawn at once


class ActionController(Controller):
    """The env's action as a controller: ``update`` writes the wrench of ``action`` (set by the
    env before each step) through :func:`quad_mj.gym.kernels.action_wrench`.

    ``rate_int`` (3,): the rate loop's integrator, rad/s^2 (thrust_rates only).
    """

    name = "gym_action"

    def __init__(self, airframe: Airframe, cfg: ControllerCfg, dt: float, mode: int, params: np.ndarray,
                 dim: int) -> None:
        super().__init__(airframe, cfg, dt)
        self.mode, self.P, self.nu = mode, params, airframe.nu
        self.action = np.zeros(dim)
        self.rate_int = np.zeros(3)
        self._w = np.zeros(4)

    def reset(self) -> None:
        self.rate_int[:] = 0.0
        self.action[:] = 0.0
        self.ut, self.tx, self.ty, self.tz = self.airframe.weight, 0.0, 0.0, 0.0

    def update(self, t: float, state: State, ref: Any) -> None:
        w = self._w
        K.action_wrench(self.mode, self.nu, self.action, self.P, self.rate_int, state.p, state.q, state.r, w)
        self.ut, self.tx, self.ty, self.tz = float(w[0]), float(w[1]), float(w[2]), float(w[3])


def _vec3(v: Any, key: str, positive: bool = True) -> tuple[float, float, float]:
    needs = f"3 finite numbers {'> 0' if positive else '>= 0'}"
    t = check_numbers(v, key, 3, needs)
    if not all(x > 0 if positive else x >= 0 for x in t):
        raise ConfigError(f"{key}: needs {needs}, got {v!r}")
    return t  # type: ignore[return-value]


def _render_size(size: Any, model: Any) -> tuple[int, int]:
    """``render_size`` as (height, width): positive integers within the model's offscreen framebuffer
    (what ``mujoco.Renderer`` can draw into; MuJoCo's default 480 x 640)."""
    g = model.vis.global_
    lim = (int(g.offheight), int(g.offwidth))
    items = list(size) if isinstance(size, (tuple, list, np.ndarray)) else []
    if not (len(items) == 2 and all(isinstance(x, numbers.Integral) and not isinstance(x, (bool, np.bool_))
                                    and 1 <= x <= m for x, m in zip(items, lim))):
        raise ConfigError(f"render_size: needs (height, width) integers from 1 to the model's offscreen framebuffer "
                          f"({lim[0]}, {lim[1]}; the MJCF's <visual><global offheight=... offwidth=...> raises it), "
                          f"got {size!r}")
    return int(items[0]), int(items[1])


class QuadEnv(gym.Env):
    """A quad-mj vehicle as a Gymnasium environment.

    Args:
      task: ``hover``, ``track`` or ``recover`` (:mod:`quad_mj.gym.tasks`).
      action_space: ``rotors`` (nu normalized actuator commands), ``thrust_torque`` (collective
        thrust + body torques normalized by the airframe's authority) or ``thrust_rates``
        (collective thrust + body-rate setpoints through the compiled rate loop); each in
        [-1, 1] with 0 the hover (docs/gym.md).
      model: a bundled airframe name or an MJCF path (default: the config's, ``paper_quad``).
      config: a config name or path (default ``paper``); overrides: ``["dotted.key=value", ...]``.
        The task sets the initial state, reference, box, duration, disturbance phases and mass
        drop; every other key (rates, integrator, gains of the expert controllers, limits,
        thrust and inertia scales) is the config's.
      attitude: observation's attitude as a rotation ``matrix`` (9) or ``quaternion`` (4).
      control_ticks: control ticks per env step (the action is held over them).
      sensors: ``none``, ``mocap`` or ``onboard`` (:mod:`quad_mj.plant.sensors`): the noise and delay
        of what the observation (and an expert) sees; rewards and the box use the true state.
      reward: reward weights to change (keys of ``REWARD_DEFAULTS``).
      rate_gains: the thrust_rates loop's ``p``, ``i``, ``i_limit``, ``max_rate_deg`` to change.
      render_mode: ``rgb_array`` or None; render_size: (height, width) pixels.
      **task_options: the fields of :class:`~quad_mj.gym.tasks.TaskOptions` (target,
        init_offset, init_yaw, duration, reference, n_waypoints, ...).

    Raises:
      ConfigError, ModelError: a bad argument, config or airframe (one-line messages).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, task: str = "hover", action_space: str = "thrust_rates", *, model: str | Path | None = None,
                 config: str | Path | None = None, overrides: list[str] | None = None, attitude: str = "matrix",
                 control_ticks: int = 1, sensors: str = "none", reward: dict[str, float] | None = None,
                 rate_gains: dict[str, Any] | None = None, render_mode: str | None = None,
                 render_size: tuple[int, int] = (240, 320), **task_options: Any) -> None:
        check_choice(task, TASKS, "task")
        self.action_kind = check_choice(action_space, ACTION_SPACES, "action_space")
        self.attitude = check_choice(attitude, ATTITUDES, "attitude")
        if render_mode is not None:
            check_choice(render_mode, tuple(self.metadata["render_modes"]), "render_mode")
        self.render_mode = render_mode
        control_ticks = check_number(control_ticks, "control_ticks", low=1, integer=True)
        check_choice(sensors, ("none", *PRESETS), "sensors")
        fields = {f.name for f in TaskOptions.__dataclass_fields__.values()} - {"task"}
        for k in task_options:
            if k not in fields:
                from quad_mj.cfgbase import closest

                hint = closest(k, sorted(fields))
                raise ConfigError(f"{k}: unknown option{f' (did you mean {hint!r}?)' if hint else ''}")
        self.options = TaskOptions(task=task, **task_options)
        self.options.validate()
        self.weights = dict(REWARD_DEFAULTS)
        for k, v in check_mapping(reward, "reward", f"weight name -> number ({', '.join(REWARD_DEFAULTS)})").items():
            if k not in REWARD_DEFAULTS:
                raise ConfigError(f"reward.{k}: unknown weight (weights: {', '.join(REWARD_DEFAULTS)})")
            self.weights[k] = check_number(v, f"reward.{k}")
        gains = dict(DEFAULT_RATE_GAINS)
        for k, v in check_mapping(rate_gains, "rate_gains",
                                  f"gain name -> 3 numbers ({', '.join(DEFAULT_RATE_GAINS)})").items():
            if k not in DEFAULT_RATE_GAINS:
                raise ConfigError(f"rate_gains.{k}: unknown gain (gains: {', '.join(DEFAULT_RATE_GAINS)})")
            gains[k] = _vec3(v, f"rate_gains.{k}", positive=k != "i")
        self.rate_gains = gains

        if overrides is not None and not (isinstance(overrides, (list, tuple))
                                          and all(isinstance(o, str) for o in overrides)):
            raise ConfigError(f"overrides: expected a list of 'dotted.key=value' strings, got {overrides!r}")
        base = load_config(config, list(overrides) if overrides is not None else None)
        if model is not None:
            base.model.path = str(resolve_model(str(model), key="model"))
        self._base: Config = base
        self.control_ticks = control_ticks
        probe = draw_episode(base, self.options, 0)
        sim = Simulation(probe.cfg)  # validates the airframe (ModelError) and the rates once
        af: Airframe = sim.airframe
        self.airframe = af
        self.render_size = _render_size(render_size, sim.model)
        sc = base.sim
        self._n_phys = sim.substeps * control_ticks
        self.dt = self._n_phys / sc.physics_hz
        """Env step, s."""
        self.sensors_cfg = SensorsCfg(preset=sensors)
        self._n_env_steps = int(round(self.options.duration_of() * sc.physics_hz)) // self._n_phys

        nu = af.nu
        mode = _MODES[self.action_kind]
        P = np.zeros(K.action_params(nu))
        P[K.P_W], P[K.P_TMAX], P[K.P_DT] = af.weight, af.max_thrust, sim.dt_control
        P[K.P_TAU : K.P_TAU + 3] = af.authority().torque
        P[K.P_WMAX : K.P_WMAX + 3] = np.radians(gains["max_rate_deg"])
        P[K.P_KP : K.P_KP + 3], P[K.P_KI : K.P_KI + 3] = gains["p"], gains["i"]
        P[K.P_ILIM : K.P_ILIM + 3] = gains["i_limit"]
        P[K.P_J : K.P_J + 9] = np.asarray(af.inertia, dtype=float).reshape(9)
        P[K.P_A : K.P_A + 4 * nu] = af.alloc.reshape(-1)
        o = K.P_A + 4 * nu
        P[o : o + nu], P[o + nu : o + 2 * nu], P[o + 2 * nu : o + 3 * nu] = af.hover_command, af.lo, af.hi
        self.action_params = P
        dim = nu if mode == K.ROTORS else 4
        self.controller = ActionController(af, base.controller, sim.dt_control, mode, P, dim)
        self.action_space = spaces.Box(-1.0, 1.0, (dim,), dtype=np.float32)
        n_att = 9 if self.attitude == "matrix" else 4
        self.obs_dim = 7 + n_att + 3 + dim
        self.observation_space = spaces.Box(-np.inf, np.inf, (self.obs_dim,), dtype=np.float32)
        self._quat = self.attitude == "quaternion"
        self._W = np.array([self.weights[k] for k in REWARD_DEFAULTS])
        self._com = np.asarray(af.com_offset, dtype=float).copy()
        self._a_prev = np.zeros(dim)
        self.state = np.zeros(20)
        """(20,) the true state now, :class:`quad_mj.types.State` slot order."""
        self.measured = self.state
        """(20,) what the observation sees (the state itself without sensors)."""
        self._sm = np.zeros(20)
        self._obs = np.zeros(self.obs_dim, dtype=np.float32)
        self.sim: Simulation | None = None
        self.episode: Episode | None = None
        self.episode_id = 0
        """Counts resets (experts reset their controller when it changes)."""
        self.k = 0
        """Env steps taken in this episode."""
        self._watcher: Any = None
        self._renderer: Any = None

    # ---- the episode ---------------------------------------------------------------------
    @property
    def n_steps(self) -> int:
        """Env steps per episode (the time limit)."""
        return self._n_env_steps

    @property
    def time(self) -> float:
        """Episode time now, s."""
        return self.k * self.dt

    def reference_row(self, k: int | None = None) -> np.ndarray:
        """(12,) the reference at env step k (default: now), RefSample slot order (a view)."""
        k = self.k if k is None else k
        return self._refs[k]

    def episode_config(self) -> Config:
        """The current episode's config (``Simulation(cfg).run()`` replays it with a controller)."""
        if self.episode is None:
            raise RuntimeError("episode_config: call reset() first")
        return self.episode.cfg

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        """Draw a new episode (all randomness from the env's generator, seeded by ``seed``).

        options: None or an empty dict; the task's options are given to ``QuadEnv(...)``.

        Raises:
          ConfigError: ``options`` is not a dict or None, or holds a key (naming it).
        """
        if options is not None:
            if not isinstance(options, dict):
                raise ConfigError(f"reset(options=...): expected a dict or None, got {type(options).__name__}")
            if options:
                raise ConfigError(f"reset(options=...): unknown key {next(iter(options))!r} (QuadEnv takes none: "
                                  "pass task options to QuadEnv(...))")
        super().reset(seed=seed)
        ep_seed = int(self.np_random.integers(0, 2**63 - 1))
        ep = draw_episode(self._base, self.options, ep_seed)
        self.episode = ep
        self.sim = sim = Simulation(ep.cfg, controller=self.controller)
        self._qpos, self._qvel = sim.data.qpos, sim.data.qvel
        self._qa, self._va = self.airframe.qpos_adr, self.airframe.qvel_adr
        n = self.n_steps
        ref = make_reference(ep.cfg.trajectory)
        self._refs = np.ascontiguousarray(ref.sample_array(np.arange(n + 1) * self.dt))
        self._refs_flat = self._refs.reshape(-1)
        self._box = ep.box.copy()
        self._sensors: Sensors | None = None
        if self.sensors_cfg.enabled:
            self._sensors = Sensors(self.sensors_cfg, self.dt, ep.sensor_rng)
            self._noise = self._sensors.draw(_CHUNK)
            self._noise_k = 0
            self.measured = self._sm
        else:
            self.measured = self.state
        self.k = 0
        self.episode_id += 1
        self._a_prev[:] = 0.0
        self.controller.action[:] = 0.0
        self._ended = False
        self._observe()
        info = {"t": 0.0, "episode_seed": ep_seed, "status": sim.status,
                "drop_time": ep.drop_time if ep.drop_time is not None else float("nan")}
        if self._watcher is not None:
            self._watcher.new_episode()
        return self._obs.copy(), info

    def _observe(self) -> tuple[float, bool]:
        K.read_state(self.time, self._qpos, self._qa, self._qvel, self._va, self._com, self.state)
        if self._sensors is not None:
            if self._noise_k == _CHUNK:
                self._noise = self._sensors.draw(_CHUNK)
                self._noise_k = 0
            s = self._sensors
            sense_tick(self.state, 0, s.P, s.bias, self._noise, 15 * self._noise_k, s.ring, self.k, self._sm, 0)
            self._noise_k += 1
        return K.observe(self.measured, self.state, self._refs_flat, 12 * self.k, self._quat, self.controller.action,
                         self._a_prev, self._box, self._W, self.dt, self._obs)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Apply ``action`` for one env step; (obs, reward, terminated, truncated, info)."""
        obs, rew, term, trunc, info = self.step_into(action, self._obs)
        return obs.copy(), rew, term, trunc, info

    def step_into(self, action: Any, out: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        """:meth:`step` writing the observation into ``out`` (obs_dim,) float32 (returned, not copied)."""
        sim = self.sim
        if sim is None:
            raise RuntimeError("step: call reset() first")
        if self._ended:
            raise RuntimeError("step: the episode has ended (terminated or truncated): call reset()")
        a = self.controller.action
        if type(action) is not np.ndarray or action.shape != a.shape or action.dtype.kind not in "biuf":
            action = self._action_array(action)  # a list, a tensor, or a wrong action: off the hot path
        self._a_prev[:] = a
        a[:] = action
        diverged = False
        try:
            sim.step(self._n_phys)
        except DivergenceError:
            diverged = True
        self.k += 1
        self._obs = out
        rew, outside = self._observe()
        terminated = diverged or outside
        truncated = not terminated and self.k >= self._n_env_steps
        self._ended = terminated or truncated
        info: dict[str, Any] = {"t": self.time}
        if terminated:
            if diverged:
                info["status"] = sim.status
            elif not np.isfinite(a).all():  # the cause, not the position it threw out of the box
                info["status"] = (f"diverged at t={self.time:.4f} s: the action "
                                  f"[{', '.join(f'{v:g}' for v in a)}] is not finite")
            else:
                p = self.state[1:4]
                b = self._box
                info["status"] = (f"diverged at t={self.time:.4f} s: position ({p[0]:.3g}, {p[1]:.3g}, {p[2]:.3g}) m "
                                  f"left the box [{b[0]:g}, {b[3]:g}] x [{b[1]:g}, {b[4]:g}] x [{b[2]:g}, {b[5]:g}]")
            np.nan_to_num(out, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
            if not math.isfinite(rew):
                rew = 0.0
        elif truncated:
            info["status"] = "completed"
        if self._watcher is not None:
            self._watcher.tick()
        return out, float(rew), terminated, truncated, info

    def _action_array(self, action: Any) -> np.ndarray:
        """``action`` as an array of the action space's shape, or ConfigError naming the space and what came."""
        try:
            arr = np.asarray(action)
        except Exception:  # e.g. a ragged list
            arr = None
        if arr is not None and arr.shape == self.action_space.shape and arr.dtype.kind in "biuf":
            return arr
        got = type(action).__name__ + ("" if arr is None else f" of shape {arr.shape}, dtype {arr.dtype}")
        raise ConfigError(f"step: the action must be {self.action_space.shape[0]} numbers, shape "
                          f"{self.action_space.shape} (action space {self.action_space}), got {got}")

    # ---- rendering and watching ----------------------------------------------------------
    def render(self) -> np.ndarray | None:
        """An RGB frame (H, W, 3) uint8 of the vehicle and its reference point, when
        ``render_mode="rgb_array"``; needs an OpenGL backend (``MUJOCO_GL``; chosen by
        ``import quad_mj`` on a headless Linux machine, see ``quad_mj.gym.render``).

        Raises:
          RuntimeError: no OpenGL context can be made (the message says how to get one).
        """
        if self.render_mode is None:
            gym.logger.warn("render: the env was made without render_mode ('rgb_array' renders frames)")
            return None
        if self.sim is None:
            raise RuntimeError("render: call reset() first")
        from quad_mj.gym.render import Frames

        if self._renderer is None:
            self._renderer = Frames(self.sim.model, self.airframe, *self.render_size)
        return self._renderer.frame(self.sim.model, self._qpos, self.state, self._refs[self.k])

    def watch(self, port: int = 0, host: str = "127.0.0.1", fps: float = 30.0) -> Any:
        """Stream the vehicle's pose and the reference to a viser viewer while the env runs.

        Returns the :class:`quad_mj.gym.watch.Watcher` (``.port``, ``.url``, ``.stop()``).
        """
        from quad_mj.gym.watch import Watcher

        if self._watcher is not None:
            self._watcher.stop()
        self._watcher = Watcher(self, host=host, port=port, fps=fps)
        return self._watcher

    def close(self) -> None:
        if self._watcher is not None:
            self._watcher.stop()
            self._watcher = None
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        super().close()
