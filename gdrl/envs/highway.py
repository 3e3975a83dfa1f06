"""highway-env's ``highway-fast-v0`` through TorchRL's ``GymEnv``, shaped for the same D3QN agent.

* ``observation="vector"``: highway's ``Kinematics`` (5 vehicles x 5 features), flattened to
  ``"observation"`` for the dueling MLP;
* ``observation="frames"``: highway's ``GrayscaleObservation`` of ``frame_size`` pixels, stacked
  ``frame_stack`` deep by highway itself, as ``"pixels_stack"`` for the D3QN CNN.

Actions are highway's ``DiscreteMetaAction`` (the order gdrl's ``meta`` set copies). ``B`` copies
run in a TorchRL ``SerialEnv``. An episode terminates when the ego vehicle crashes and is
truncated at ``duration``, so "success" is reaching the time limit.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import partial

from torchrl.envs import (
    Compose,
    EnvBase,
    FlattenObservation,
    GymEnv,
    RenameTransform,
    SerialEnv,
    TransformedEnv,
)

__all__ = ["make_highway_env"]


def _single(env_id: str, config: dict, observation: str) -> EnvBase:
    import highway_env  # noqa: F401  (registers the highway envs with gymnasium)

    # The observation transform goes on each copy: on the outer SerialEnv, a partial reset of one
    # copy writes its raw (5, 5) observation into the flattened (25,) slot and fails.
    if observation == "vector":
        transform = FlattenObservation(-2, -1, in_keys=["observation"])
    else:
        transform = RenameTransform(["observation"], ["pixels_stack"])
    return TransformedEnv(GymEnv(env_id, config=config), transform)


def make_highway_env(
    *,
    kind: str = "highway",
    id: str = "highway-fast-v0",
    observation: str = "vector",
    frame_size: int = 64,
    frame_stack: int = 4,
    batch_size: Sequence[int] = (8,),
    seed: int = 0,
    device: str = "cpu",
    duration: int = 30,
) -> EnvBase:
    """``batch_size`` highway worlds as one TorchRL env (keywords are the ``env=highway`` keys)."""
    if kind != "highway":
        raise ValueError(f"env.kind must be highway here, got {kind!r}")
    if observation not in ("vector", "frames"):
        raise ValueError(
            f"env.observation: unknown observation {observation!r}; choose vector or frames"
        )
    if frame_stack < 1:
        raise ValueError(f"env.frame_stack must be >= 1, got {frame_stack}")
    worlds = int(batch_size[0])
    if worlds < 1:
        raise ValueError(f"env.batch_size must be [B] with B >= 1, got {list(batch_size)}")
    config: dict = {"duration": duration}  # [s] at 1 decision per second
    if observation == "frames":
        config["observation"] = {
            "type": "GrayscaleObservation",
            "observation_shape": (frame_size, frame_size),
            "stack_size": frame_stack,
            "weights": [0.2989, 0.5870, 0.1140],
            "scaling": 1.75,
        }
    env = SerialEnv(worlds, partial(_single, id, config, observation), device=device)
    env.set_seed(seed)
    return TransformedEnv(env, Compose())  # transforms appended by callers (RewardSum) go here
