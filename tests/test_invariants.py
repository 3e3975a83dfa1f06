"""The env's invariants, property-based (hypothesis): random valid configs (beams, dt, cane
length, hitch offset, map sizes, scenarios, pedestrians) driven by random action sequences."""

from __future__ import annotations

import math

import pytest
import torch
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import gdrl
from gdrl.world.scenarios import ScenarioError

CONFIGS = st.fixed_dictionaries(
    {
        "beams": st.integers(4, 96),
        "dt": st.sampled_from([0.2, 0.3, 0.4, 0.5]),
        "cane_length": st.floats(1.0, 2.0),
        "hitch_offset": st.floats(0.0, 0.35),
        "map_size": st.sampled_from([[70, 70], [80, 120], [100, 100]]),
        "scenario": st.sampled_from(["random", "corridor"]),
        "pedestrians": st.sampled_from([0, 3]),
        "seed": st.integers(0, 2**16),
    }
)
ACTIONS = st.lists(st.integers(0, 63), min_size=4, max_size=20)
FUZZ = settings(
    max_examples=25,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    derandomize=True,  # the same cases every run: a failure reproduces
)


def build(c: dict, worlds: int = 4):
    return gdrl.make_env(
        batch_size=[worlds],
        pool_size=3,
        scenario=c["scenario"],
        map_size=c["map_size"],
        dt=c["dt"],
        seed=c["seed"],
        lidar={"beams": c["beams"]},
        robot={"cane_length": c["cane_length"], "hitch_offset": c["hitch_offset"]},
        pedestrians={"count": c["pedestrians"]},
    )


def cane_lengths(td, hitch_offset: float) -> torch.Tensor:
    robot, follower = td["robot_pose"], td["follower_pose"]
    heading = torch.stack((torch.cos(robot[:, 2]), torch.sin(robot[:, 2])), dim=-1)
    hitch = robot[:, :2] - hitch_offset * heading
    return (follower[:, :2] - hitch).norm(dim=-1)


def assert_in_specs(env, td, *, reset: bool = False) -> None:
    parts = ["full_observation_spec", "full_done_spec"] + ([] if reset else ["full_reward_spec"])
    for part in parts:
        spec = env.output_spec[part]
        for key in spec.keys(True, True):
            value = td[key]
            if value.is_floating_point():
                assert torch.isfinite(value).all(), key
            assert spec[key].is_in(value), key


def crossed_a_wall(env, before, after, map_index) -> torch.Tensor:
    """``(B,)``: whether the straight path of the robot's or the follower's centre between two
    poses passes an occupied cell."""
    grids = env.pool.grids
    hit = torch.zeros(before.shape[0], dtype=torch.bool)
    for key in ("robot_pose", "follower_pose"):
        a, b = before[key][:, None, :2], after[key][:, None, :2]
        path = a + (b - a) * torch.linspace(0, 1, 9).view(1, -1, 1)
        hit |= grids.is_occupied(map_index, path).any(-1)
    return hit


@given(config=CONFIGS, actions=ACTIONS)
@FUZZ
def test_random_configs_and_actions_keep_the_invariants(config, actions):
    try:
        env = build(config)
    except (ValueError, ScenarioError) as refused:  # an invalid combination, refused by name
        event(f"refused: {str(refused)[:60]}")
        assert "env." in str(refused) or "robot" in str(refused)
        return
    event("built")
    offset = config["hitch_offset"]
    td = env.reset()
    assert_in_specs(env, td, reset=True)
    for a in actions:
        td["action"] = torch.full((4,), a % env.n_actions)
        before = td.clone()
        out = env.step(td)
        after = out["next"]
        assert_in_specs(env, after)
        lengths = cane_lengths(after, offset)
        assert (lengths - config["cane_length"]).abs().max() <= 1e-5
        # a body whose path crosses an occupied cell is caught by the step's contacts
        crossed = crossed_a_wall(env, before, after, after["map_index"].reshape(-1))
        caught = after["collision", "robot"] | after["collision", "follower"]
        assert not (crossed & ~caught).any()
        _, td = env.step_and_maybe_reset(out)


@given(config=CONFIGS, reset_mask=st.lists(st.booleans(), min_size=4, max_size=4))
@FUZZ
def test_a_partial_reset_touches_only_the_worlds_reset(config, reset_mask):
    try:
        env = build(config)
    except (ValueError, ScenarioError):
        return
    td = env.reset()
    for a in (1, 3, 1):  # move away from the starts
        td["action"] = torch.full((4,), a % env.n_actions)
        td = env.step(td)["next"]
    mask = torch.tensor(reset_mask)
    keep = ~mask
    before = {k: td[k].clone() for k in ("robot_pose", "follower_pose", "episode_index")}
    state = env._state.clone()
    td["_reset"] = mask.unsqueeze(-1)
    reset = env.reset(td)
    for key, value in before.items():
        assert torch.equal(reset[key][keep], value[keep]), key
    assert torch.equal(env._state[keep], state[keep])


@given(config=CONFIGS)
@FUZZ
def test_the_same_seed_builds_the_same_scenario_pool(config):
    try:
        a, b = build(config, worlds=2), build(config, worlds=2)
    except (ValueError, ScenarioError):
        return
    assert torch.equal(a.pool.grids.occupied, b.pool.grids.occupied)
    assert torch.equal(a.pool.start, b.pool.start)
    assert torch.equal(a.pool.targets, b.pool.targets)
    assert torch.equal(a.pool.map_index, b.pool.map_index)


def test_the_fuzzed_configs_are_mostly_buildable():
    """The strategies above must exercise the env, not only its refusals."""
    built = 0
    for seed, scenario in enumerate(["random", "corridor"] * 3):
        config = {
            "beams": 16, "dt": 0.5, "cane_length": 1.0 + 0.2 * seed, "hitch_offset": 0.05 * seed,
            "map_size": [70, 70], "scenario": scenario, "pedestrians": 3 * (seed % 2),
            "seed": seed,
        }  # fmt: skip
        try:
            build(config)
            built += 1
        except (ValueError, ScenarioError):
            pass
    assert built >= 5


@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_a_non_finite_setting_is_refused_by_name(value):
    with pytest.raises((ValueError, ScenarioError), match=r"dt|cane_length"):
        gdrl.make_env(batch_size=[1], pool_size=1, dt=value)
