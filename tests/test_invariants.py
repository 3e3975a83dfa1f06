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


class Drawn:
    """The envs a property test built from its drawn configs: a refusal must name the setting,
    and nine draws in ten must build, so that the properties test the env, not its refusals."""

    def __init__(self) -> None:
        self.drawn = self.built = 0

    def build(self, config: dict, worlds: int = 4):
        self.drawn += 1
        try:
            env = build(config, worlds)
        except (ValueError, ScenarioError) as refused:  # an invalid combination, by name
            event(f"refused: {str(refused)[:60]}")
            assert "env." in str(refused) or "robot" in str(refused), refused
            return None
        event("built")
        self.built += 1
        return env

    def check(self) -> None:
        assert self.drawn >= FUZZ.max_examples, self.drawn
        assert self.built >= 0.9 * self.drawn, f"{self.built} of {self.drawn} configs built"


def holds_for_drawn_configs(prop, **strategies) -> None:
    """``prop(env, config, **drawn)`` on the env of every drawn config that builds, with the
    other arguments drawn from ``strategies``; then the share of configs built is checked."""
    drawn = Drawn()

    @given(config=CONFIGS, rest=st.fixed_dictionaries(strategies))
    @FUZZ
    def check(config, rest):
        env = drawn.build(config)
        if env is not None:
            prop(env, config, **rest)

    check()
    drawn.check()


def test_random_configs_and_actions_keep_the_invariants():
    holds_for_drawn_configs(keeps_the_invariants, actions=ACTIONS)


def keeps_the_invariants(env, config: dict, actions: list[int]) -> None:
    """Outputs in their specs, the cane at its length, no wall crossed uncaught, step by step."""
    td = env.reset()
    assert_in_specs(env, td, reset=True)
    for a in actions:
        td["action"] = torch.full((4,), a % env.n_actions)
        before = td.clone()
        out = env.step(td)
        after = out["next"]
        assert_in_specs(env, after)
        lengths = cane_lengths(after, config["hitch_offset"])
        assert (lengths - config["cane_length"]).abs().max() <= 1e-5
        # a body whose path crosses an occupied cell is caught by the step's contacts
        crossed = crossed_a_wall(env, before, after, after["map_index"].reshape(-1))
        caught = after["collision", "robot"] | after["collision", "follower"]
        assert not (crossed & ~caught).any()
        _, td = env.step_and_maybe_reset(out)


# some worlds reset and some not: an all-false or all-true mask would test nothing
MIXED_MASKS = st.lists(st.booleans(), min_size=4, max_size=4).filter(lambda m: 0 < sum(m) < 4)


def test_a_partial_reset_touches_only_the_worlds_reset():
    holds_for_drawn_configs(resets_only_its_worlds, reset_mask=MIXED_MASKS)


def resets_only_its_worlds(env, config: dict, reset_mask: list[bool]) -> None:
    """The worlds kept keep their state; the worlds reset stand at their new episode's start."""
    mask = torch.tensor(reset_mask)
    td = env.reset()
    for a in (1, 3, 1):  # move away from the starts
        td["action"] = torch.full((4,), a % env.n_actions)
        td = env.step(td)["next"]
    keep = ~mask
    before = {k: td[k].clone() for k in ("robot_pose", "follower_pose", "episode_index")}
    state = env._state.clone()
    td["_reset"] = mask.unsqueeze(-1)
    reset = env.reset(td)
    for key, value in before.items():
        assert torch.equal(reset[key][keep], value[keep]), key
    assert torch.equal(env._state[keep], state[keep])
    start = env.pool.start[reset["episode_index"][mask, 0]]
    assert torch.equal(reset["robot_pose"][mask], start)
    assert (reset["hitch_angle"][mask] == 0).all()  # the follower straight behind
    assert (env._steps[mask] == 0).all() and (env._steps[keep] == 3).all()


def test_the_same_seed_builds_the_same_scenario_pool():
    holds_for_drawn_configs(builds_the_same_pool)


def builds_the_same_pool(env, config: dict) -> None:
    """A second env of the same config draws the same maps, starts, targets and map indices."""
    again = build(config)
    for key in ("start", "targets", "map_index"):
        assert torch.equal(getattr(env.pool, key), getattr(again.pool, key)), key
    assert torch.equal(env.pool.grids.occupied, again.pool.grids.occupied)


@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_a_non_finite_setting_is_refused_by_name(value):
    with pytest.raises((ValueError, ScenarioError), match=r"dt|cane_length"):
        gdrl.make_env(batch_size=[1], pool_size=1, dt=value)
