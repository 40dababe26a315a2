"""The paper's controllers and the standard baselines as expert policies for any task.

``expert(name, env)`` returns a policy ``obs -> action`` that runs the registered controller
``name`` (``gftsm_rbf``, ``gftsm``, ``pid``, ``se3`` or a user's) on the env's state (what
the observation sees: with ``sensors`` the measured state) and reference, at the env's step,
and converts its wrench into the env's action space
(:func:`quad_mj.gym.kernels.action_from_wrench`):

* ``rotors``: the mixer's commands for the wrench (the simulation's saturation policy),
  normalized;
* ``thrust_torque``: thrust and torques normalized, clipped to the airframe's authority;
* ``thrust_rates``: the body-rate setpoint for which the env's rate loop produces the
  controller's torque at this tick (the loop inverted with its integrator state), clipped
  to the rate limits.

The controller takes its gains from the env's config (``controller`` section; ``params``
only when the config names this controller) and is reset at every new episode. For a
vector env the policy maps (num_envs, obs_dim) to (num_envs, act_dim), one controller per
vehicle.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

from quad_mj.controllers.base import get_controller
from quad_mj.gym import kernels as K
from quad_mj.types import RefSample, State
from quad_mj.vehicle.mixer import Mixer

__all__ = ["Expert", "VectorExpert", "expert", "EXPERTS"]

EXPERTS = ("gftsm_rbf", "gftsm", "pid", "se3")
"""The built-in experts (any registered controller name works)."""


class Expert:
    """Controller ``name`` as a policy of the single env ``env`` (see the module docstring)."""

    def __init__(self, name: str, env: Any) -> None:
        u = env.unwrapped
        self.env = u
        cfg = copy.deepcopy(u._base.controller)
        if cfg.name != name:
            cfg.params = {}
        cfg.name = name
        self.controller = get_controller(name, key="expert")(u.airframe, cfg, u.dt)
        self.name = name
        af = u.airframe
        self._mode = K._modes_of(u.action_kind)
        self._nu = af.nu
        self._mix = Mixer(af, self.controller.cfg.limits.hold_collective).buf.copy()  # the controller's own limits
        self._u = np.zeros(af.nu)
        self._w = np.zeros(4)
        self._a = np.zeros(u.action_space.shape[0])
        self._Jinv = np.linalg.inv(np.asarray(af.inertia, dtype=float)).reshape(-1).copy()
        self._state, self._ref = State(), RefSample()
        self._episode = -1

    def __call__(self, obs: Any = None) -> np.ndarray:
        """The action for the env's current step (``obs`` is not needed: the controller reads
        the env's state)."""
        u = self.env
        c = self.controller
        if u.episode_id != self._episode:
            c.reset()
            self._episode = u.episode_id
        st, s = u.measured, self._state
        for i, k in enumerate(State.__slots__):
            setattr(s, k, float(st[i]))
        row, r = u.reference_row(), self._ref
        for i, k in enumerate(RefSample.__slots__):
            setattr(r, k, float(row[i]))
        c.update(u.time, s, r)
        w = self._w
        w[0], w[1], w[2], w[3] = c.ut, c.tx, c.ty, c.tz
        K.action_from_wrench(self._mode, self._nu, w, u.action_params, u.controller.rate_int, self._Jinv,
                             float(st[13]), float(st[14]), float(st[15]), self._mix, self._u, self._a)
        return self._a.astype(np.float32)


class VectorExpert:
    """Controller ``name`` as a policy of a vector env: one :class:`Expert` per vehicle."""

    def __init__(self, name: str, venv: Any) -> None:
        self.experts = [Expert(name, e) for e in venv.unwrapped.envs]
        self._out = np.zeros(venv.action_space.shape, dtype=np.float32)

    def __call__(self, obs: Any = None) -> np.ndarray:
        for i, e in enumerate(self.experts):
            self._out[i] = e()
        return self._out.copy()


def expert(name: str, env: Any) -> Expert | VectorExpert:
    """The policy ``obs -> action`` of controller ``name`` for ``env`` (a :class:`QuadEnv`, a
    wrapper of one, or a :class:`QuadVectorEnv`).

    Raises:
      ConfigError: no controller of that name (names the closest); TypeError: not a quad-mj env.
    """
    from quad_mj.gym.env import QuadEnv
    from quad_mj.gym.vector import QuadVectorEnv

    u = env.unwrapped
    if isinstance(u, QuadVectorEnv):
        get_controller(name, key="expert")
        return VectorExpert(name, u)
    if not isinstance(u, QuadEnv):
        raise TypeError(f"expert: needs a quad-mj env (QuadEnv or QuadVectorEnv), got {type(u).__name__}")
    return Expert(name, env)
