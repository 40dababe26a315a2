"""quad-mj as Gymnasium environments (the optional extra: ``pip install 'quad-mj[gym]'``).

Importing this module registers the ids ``quad_mj/Hover-v0``, ``quad_mj/Track-v0`` and
``quad_mj/Recover-v0`` (``gymnasium.make`` also finds them as
``"quad_mj.gym:quad_mj/Hover-v0"`` without an import); ``gymnasium.make_vec`` builds the
:class:`QuadVectorEnv`. ``quad_mj`` itself never imports gymnasium. Guide: ``docs/gym.md``.
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError as e:  # tests/integration/test_gym.py hides gymnasium to check the message
    raise ImportError("quad_mj.gym needs gymnasium: pip install 'quad-mj[gym]'") from e

from quad_mj.gym.env import ACTION_SPACES, ATTITUDES, REWARD_DEFAULTS, QuadEnv
from quad_mj.gym.experts import EXPERTS, Expert, VectorExpert, expert
from quad_mj.gym.tasks import TASKS, TRACK_REFERENCES, TaskOptions
from quad_mj.gym.vector import QuadVectorEnv

__all__ = ["QuadEnv", "QuadVectorEnv", "expert", "Expert", "VectorExpert", "EXPERTS", "TASKS", "TRACK_REFERENCES",
           "ACTION_SPACES", "ATTITUDES", "REWARD_DEFAULTS", "TaskOptions", "ENV_IDS", "register_envs"]

ENV_IDS = {"quad_mj/Hover-v0": "hover", "quad_mj/Track-v0": "track", "quad_mj/Recover-v0": "recover"}
"""Registered id -> task."""


def register_envs() -> None:
    """Register :data:`ENV_IDS` with gymnasium (idempotent)."""
    for env_id, task in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point="quad_mj.gym.env:QuadEnv",
                               vector_entry_point="quad_mj.gym.vector:QuadVectorEnv", kwargs={"task": task})


register_envs()
