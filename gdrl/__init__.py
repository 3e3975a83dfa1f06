"""gdrl: guide-dog robot navigation with Dueling DQN, on TorchRL.

``import gdrl`` gives the batched TorchRL environment and registers ``gdrl/GuideDog-v0`` with
gymnasium (one world, for other libraries).
"""

from __future__ import annotations

import gymnasium as _gym

from gdrl.envs.factory import make_env
from gdrl.envs.guide_dog import GuideDogEnv

__all__ = ["GuideDogEnv", "__version__", "make_env"]
__version__ = "0.1.0"

if "gdrl/GuideDog-v0" not in _gym.registry:
    _gym.register(
        id="gdrl/GuideDog-v0",
        entry_point="gdrl.envs.gym:GuideDogGymEnv",
        max_episode_steps=None,  # the env truncates itself at env.max_steps
    )
