"""gdrl/GuideDog-v0: one world through gymnasium, for other libraries."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import gdrl  # noqa: F401  (registers the env)


@pytest.mark.parametrize("observation", ["vector", "frames", "vector_clearance"])
def test_gymnasium_env_checker(observation):
    env = gym.make("gdrl/GuideDog-v0", observation=observation, pool_size=4)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert set(info) >= {"robot_pose", "follower_pose", "robot_collision", "follower_collision"}


def test_seeded_reset_is_deterministic_and_episode_runs_to_an_end():
    env = gym.make("gdrl/GuideDog-v0", pool_size=4, max_steps=40)
    first, _ = env.reset(seed=5)
    again, _ = env.reset(seed=5)
    assert np.array_equal(first, again)
    ended = False
    for _ in range(40):
        _, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        assert isinstance(reward, float)
        if terminated or truncated:
            ended = True
            break
    assert ended


def test_bad_input():
    with pytest.raises(ValueError, match="one world"):
        gym.make("gdrl/GuideDog-v0", batch_size=[4])
    with pytest.raises(ValueError, match="FrameStackObservation"):
        gym.make("gdrl/GuideDog-v0", observation_history=4)
    with pytest.raises(ValueError, match="frame alone"):
        gym.make("gdrl/GuideDog-v0", observation="frames", frame_pair_state=True)
    env = gym.make("gdrl/GuideDog-v0", pool_size=2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="not in"):
        env.unwrapped.step(7)
