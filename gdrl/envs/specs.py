"""The TorchRL specs of a :class:`~gdrl.envs.guide_dog.GuideDogEnv`: its observation (the
observation kind's keys and the ground truth), action, reward and done specs."""

from __future__ import annotations

import torch
from torchrl.data import Bounded, Categorical, Composite, Unbounded

__all__ = ["guide_dog_specs"]


def guide_dog_specs(env) -> tuple[Composite, Categorical, Unbounded, Composite]:
    """``(observation_spec, action_spec, reward_spec, done_spec)`` of ``env``."""
    b, dev = env.batch_size, env.device

    def flag():
        return Categorical(2, (*b, 1), dtype=torch.bool, device=dev)

    def real(*shape):
        return Unbounded((*b, *shape), device=dev)

    def index():
        return Unbounded((*b, 1), dtype=torch.long, device=dev)

    collisions = {"robot": flag(), "follower": flag(), "jackknife": flag()}
    truth = {}
    pedestrians = env.config.pedestrians.count
    if pedestrians:  # a static world has none of these keys
        collisions["pedestrian"] = flag()
        truth = {
            "pedestrian_pose": real(pedestrians, 3),
            "pedestrian_velocity": real(pedestrians, 2),
        }
        truth["pedestrian_clearance"] = real(1)
    observation = Composite(
        **env.observation_type.specs(b),
        robot_pose=real(3),
        follower_pose=real(3),
        lidar_ranges=Bounded(0.0, env.lidar.max_range, (*b, env.lidar.beams), device=dev),
        hitch_angle=real(1),
        speed=real(1),
        turn_rate=real(1),
        local_target=real(2),
        target_index=index(),
        episode_index=index(),
        map_index=index(),
        success=flag(),
        collision=Composite(**collisions, shape=b, device=dev),
        reward_terms=Composite({n: real(1) for n in env.reward_terms}, shape=b, device=dev),
        **truth,
        shape=b,
        device=dev,
    )
    action = Categorical(env.action_set.n, b, device=dev)
    reward = Unbounded((*b, 1), device=dev)
    done = Composite(done=flag(), terminated=flag(), truncated=flag(), shape=b, device=dev)
    return observation, action, reward, done
