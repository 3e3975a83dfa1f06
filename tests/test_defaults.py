"""Each default is written once: ``gdrl.GuideDogEnv()`` is the world of the default Hydra config,
and the YAML variants state only what differs."""

from __future__ import annotations

import dataclasses

import pytest
import torch

import gdrl
from gdrl.envs.config import GuideDogConfig, LidarConfig, from_mapping
from gdrl.envs.factory import env_kwargs_from_config
from gdrl.envs.guide_dog import resolve_config
from gdrl.envs.rewards import RewardConfig
from tests.conftest import composed


def test_python_defaults_are_the_default_config():
    cfg = composed()
    kwargs = env_kwargs_from_config(cfg.env, cfg.reward)
    reward = from_mapping(RewardConfig, kwargs.pop("reward"), "reward")
    assert resolve_config(None, {}) == resolve_config(None, kwargs) == GuideDogConfig()
    assert reward == RewardConfig()
    # the values the agent of `make train` sees, written in the dataclass and nowhere else
    assert GuideDogConfig().lidar.observation_range == 4.0 and GuideDogConfig().batch_size == [64]


def test_default_env_observes_what_the_default_config_env_observes():
    small = {"pool_size": 4, "batch_size": [4], "lidar": {"compile": False}}
    from_python = gdrl.GuideDogEnv(**small)
    cfg = composed("env.pool_size=4", "env.batch_size=[4]", "env.lidar.compile=false")
    from_config = gdrl.make_env(cfg)
    assert from_python.config == from_config.config
    a, b = from_python.reset(), from_config.reset()
    assert torch.equal(a["observation"], b["observation"])
    action = torch.full((4,), 3)
    a = from_python.step(a.set("action", action))["next"]
    b = from_config.step(b.set("action", action))["next"]
    assert torch.equal(a["observation"], b["observation"]) and torch.equal(a["reward"], b["reward"])


def test_variants_state_only_what_differs():
    import yaml

    from tests.conftest import CONF

    for name, keys in (
        ("sensors/ideal", {"defaults", "lidar", "cane_sensor"}),
        ("robot/igdr", set()),
    ):
        raw = yaml.safe_load(open(f"{CONF}/env/{name}.yaml")) or {}
        assert set(raw) == keys, name
    assert yaml.safe_load(open(f"{CONF}/env/sensors/ideal.yaml"))["lidar"] == {"noise_std": 0.0}
    ideal = composed("env/sensors=ideal").env
    assert ideal.lidar.noise_std == 0.0 and ideal.cane_sensor.noise_std == 0.0
    # everything else is the default sensor
    defaults = dataclasses.asdict(LidarConfig())
    assert {k: v for k, v in ideal.lidar.items() if k != "noise_std"} == {
        k: v for k, v in defaults.items() if k != "noise_std"
    }
    robot_only = composed("reward=robot_only").reward
    assert robot_only.weights.follower_collision == 0 and robot_only.weights.speed == 0.05
    assert robot_only.weights.jackknife == 0 and not robot_only.terminate_on_jackknife


def test_config_object_and_keywords_build_the_same_world():
    config = GuideDogConfig(batch_size=[2], pool_size=2, scenario="corridor")
    config.lidar.compile = False
    by_object = gdrl.GuideDogEnv(config)
    by_keywords = gdrl.GuideDogEnv(
        batch_size=[2], pool_size=2, scenario="corridor", lidar={"compile": False}
    )
    assert by_object.config == by_keywords.config
    # keywords on top of a config object replace those keys only, nested ones included
    config.lidar.beams = 16
    on_top = resolve_config(config, {"max_steps": 7, "lidar": {"noise_std": 0.0}})
    assert on_top.max_steps == 7 and on_top.lidar.noise_std == 0.0
    assert on_top.lidar.beams == 16 and not on_top.lidar.compile
    assert dataclasses.replace(on_top, max_steps=config.max_steps, lidar=config.lidar) == config


@pytest.mark.parametrize(
    "override, message",
    [
        ("env.lidar.beams=many", "beams"),  # the schema types every key
        ("env.robot.cane_length=long", "cane_length"),
        ("reward.terminate_on_jackknife=maybe", "terminate_on_jackknife"),
    ],
)
def test_schema_refuses_mistyped_values_at_composition(override, message):
    with pytest.raises(Exception, match=message):
        composed(override)


def test_a_forced_new_key_is_refused_by_the_env():
    """``+key=value`` makes Hydra add a key past the schema; the env still names it."""
    with pytest.raises(ValueError, match="cane_lenght"):
        gdrl.make_env(composed("+env.robot.cane_lenght=1.2", "env.pool_size=2"))
