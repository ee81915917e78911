"""The imitation environment (Gymnasium): observation, action, reward, termination.

Importing this package registers ``hoic/HOImitation-v0``::

    import gymnasium as gym
    import hoic.envs

    env = gym.make("hoic/HOImitation-v0", object_name="box", sequences=[seq])
"""

from __future__ import annotations

import gymnasium

from hoic.envs.config import (
    ActionConfig,
    Curriculum,
    EnvConfig,
    RewardConfig,
    RewardForm,
    TerminationConfig,
)
from hoic.envs.env import HOImitationEnv
from hoic.envs.observation import observation_size
from hoic.envs.reference import Reference, build_reference

ENV_ID = "hoic/HOImitation-v0"
"""The registered Gymnasium id."""

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="hoic.envs.env:HOImitationEnv")

__all__ = [
    "ENV_ID",
    "ActionConfig",
    "Curriculum",
    "EnvConfig",
    "HOImitationEnv",
    "Reference",
    "RewardConfig",
    "RewardForm",
    "TerminationConfig",
    "build_reference",
    "observation_size",
]
