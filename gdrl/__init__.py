"""gdrl: guide-dog robot navigation with Dueling DQN, on TorchRL.

``import gdrl`` gives the batched TorchRL environment, registers ``gdrl/GuideDog-v0`` with
gymnasium (one world, for other libraries) and the env and reward schemas with Hydra's
ConfigStore (for composing gdrl's configs from your own code).
"""

from __future__ import annotations

__version__ = "0.1.0"

try:
    import torch as _torch  # noqa: F401
except ImportError:  # a robot computer with gdrl.deploy alone (numpy and onnxruntime)
    __all__ = ["__version__"]
else:
    import gymnasium as _gym

    from gdrl import config as _config  # noqa: F401  (registers the Hydra schemas)
    from gdrl.baselines import feasibility as _feasibility  # noqa: F401  (the pools' oracle)
    from gdrl.baselines import routes as _routes  # noqa: F401  (env.route=lattice)
    from gdrl.envs.config import GuideDogConfig
    from gdrl.envs.factory import make_env
    from gdrl.envs.guide_dog import GuideDogEnv
    from gdrl.loading import load_policy

    __all__ = ["GuideDogConfig", "GuideDogEnv", "__version__", "load_policy", "make_env"]

    if "gdrl/GuideDog-v0" not in _gym.registry:
        _gym.register(
            id="gdrl/GuideDog-v0",
            entry_point="gdrl.envs.gym:GuideDogGymEnv",
            max_episode_steps=None,  # the env truncates itself at env.max_steps
        )
