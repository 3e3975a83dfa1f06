"""The Hydra configs compose, every group option builds, overrides reach the env."""

from __future__ import annotations

import subprocess
import sys

import pytest

import gdrl
from tests.conftest import composed as compose_config


def composed(*overrides):
    return compose_config("env.pool_size=4", *overrides, config_name="demo")


@pytest.mark.parametrize("actions, n", [("meta", 5), ("lattice", 9), ("arc", 5)])
def test_action_groups_set_the_action_count(actions, n):
    env = gdrl.make_env(composed(f"env/actions={actions}"))
    assert env.action_spec.space.n == n


@pytest.mark.parametrize("sensors", ["default", "ideal"])
def test_sensor_groups(sensors):
    env = gdrl.make_env(composed(f"env/sensors={sensors}"))
    assert env.lidar.beams == 64
    assert (env.lidar.noise_std == 0.0) == (sensors == "ideal")


def test_reward_groups_are_the_ablation():
    paper = gdrl.make_env(composed("reward=paper"))
    robot_only = gdrl.make_env(composed("reward=robot_only"))
    follower_terms = {"follower_collision", "follower_in_margin", "jackknife"}
    for name in follower_terms:
        assert paper.reward_config.weights[name] < 0
        assert robot_only.reward_config.weights[name] == 0
    assert paper.reward_config.terminate_on_follower_collision
    assert paper.reward_config.terminate_on_jackknife
    assert not robot_only.reward_config.terminate_on_follower_collision
    assert not robot_only.reward_config.terminate_on_jackknife
    same = {k: v for k, v in paper.reward_config.weights.items() if k not in follower_terms}
    assert all(robot_only.reward_config.weights[k] == v for k, v in same.items())


def test_overrides_reach_the_env():
    env = gdrl.make_env(
        composed(
            "env.scenario=corridor",
            "env.observation=frames",
            "env.frame_stack=2",
            "env.batch_size=[3]",
            "env.robot.cane_length=1.2",
            "seed=5",
            "reward.weights.heading=0.5",
        )
    )
    base = env.base_env
    assert base.scenario == "corridor" and base.batch_size == (3,)
    assert base.robot.cane_length == 1.2
    assert base.reward_config.weights["heading"] == 0.5
    assert env.reset()["pixels_stack"].shape == (3, 2, 64, 64)


def test_misspelt_key_is_an_error_naming_it():
    with pytest.raises(Exception, match="cane_lenght"):
        gdrl.make_env(composed("+env.robot.cane_lenght=1.2"))
    with pytest.raises(Exception, match="maze"):
        composed("env/actions=maze")


def test_demo_writes_the_picture(tmp_path):
    out = tmp_path / "run"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "gdrl.demo",
            f"hydra.run.dir={out}",
            "episodes=2",
            "max_steps=60",
            "env.pool_size=4",
            "env.scenario=corridor",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert (out / "trajectories.png").stat().st_size > 10_000
    assert (out / "demo.json").exists()
