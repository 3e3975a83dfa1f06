"""The env's invariants, property-based (hypothesis): random valid configs (beams, dt, cane
length, hitch offset, map sizes, scenarios, pedestrians) driven by random action sequences."""

from __future__ import annotations

import copy
import functools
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


# The training config's ranges: each key, and what a value must be to be accepted
def _integral(v, low):
    return isinstance(v, int | float) and math.isfinite(v) and v == int(v) and v >= low


TRAIN_RANGES = {
    "algo.lr": lambda v: 0 < v < math.inf,
    "algo.gamma": lambda v: 0 < v <= 1,
    "algo.max_grad_norm": lambda v: 0 < v < math.inf,
    "algo.num_updates": lambda v: _integral(v, 1),
    "algo.n_steps": lambda v: _integral(v, 1),
    "algo.init_random_frames": lambda v: _integral(v, 0),
    "algo.batch_size": lambda v: _integral(v, 1) and v <= 100_000,  # the buffer's size
    "algo.exploration.eps_init": lambda v: 0 <= v <= 1,
    "algo.exploration.eps_end": lambda v: 0 <= v <= 1,
    "algo.target_update.tau": lambda v: 0 < v <= 1,
    "eval.episodes": lambda v: _integral(v, 1),
}
HOSTILE = st.sampled_from(
    [math.nan, math.inf, -math.inf, 0, -1, 0.5, 1, 1e9, 10**400, True, "1", None]
)
ANY_VALUE = st.one_of(
    HOSTILE,
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**7), 10**7),
    st.booleans(),
    st.text(max_size=3),
    st.none(),
)


@functools.cache
def _train_config():
    from tests.conftest import composed

    return composed("algo.buffer_size=100000", "algo.target_update.kind=soft")


@given(key=st.sampled_from(sorted(TRAIN_RANGES)), value=ANY_VALUE)
@settings(FUZZ, max_examples=200)
def test_the_training_config_accepts_exactly_its_ranges(key, value):
    """``validate_train_config`` accepts a value in the key's range and refuses any other (a
    string, None, a bool, NaN, infinity, out of range) with a ConfigError naming the key."""
    from omegaconf import OmegaConf
    from omegaconf.errors import ValidationError

    from gdrl.config import ConfigError, validate_train_config

    cfg = copy.deepcopy(_train_config())
    try:
        OmegaConf.update(cfg, key, value, force_add=False)
    except ValidationError:  # the schema's own type refuses it, naming the key
        event("refused by the schema")
        return
    number = isinstance(value, int | float) and not isinstance(value, bool)
    number = number and abs(value) < 1e300  # an integer beyond any float is no setting
    valid = number and not math.isnan(value) and TRAIN_RANGES[key](value)
    if valid:
        validate_train_config(cfg)
        event("accepted")
    else:
        with pytest.raises(ConfigError, match=key.rsplit(".", 1)[-1]):
            validate_train_config(cfg)
        event("refused")


ANY_NUMBER = st.floats(allow_nan=True, allow_infinity=True)
VALID_MAP = st.fixed_dictionaries(
    {
        "resolution": st.floats(0.01, 1.0),
        "origin": st.lists(st.floats(-50, 50), min_size=3, max_size=3),
        "negate": st.sampled_from([0, 1]),
        "occupied_thresh": st.floats(0.5, 1.0),
        "free_thresh": st.floats(0.0, 0.5),
        "mode": st.sampled_from(["trinary", "scale", "raw"]),
        "image": st.just("map.pgm"),
    }
)
BROKEN_MAP = {  # one key at a time, with any value
    "resolution": st.one_of(HOSTILE, ANY_NUMBER, st.text(max_size=2)),
    "origin": st.one_of(st.lists(st.one_of(HOSTILE, ANY_NUMBER), max_size=4), st.none()),
    "negate": st.sampled_from([2, "yes", None]),
    "occupied_thresh": st.one_of(ANY_NUMBER, st.text(max_size=2)),
    "free_thresh": st.one_of(ANY_NUMBER, st.booleans()),
    "mode": st.sampled_from(["quantum", 3]),
    "image": st.sampled_from(["absent.pgm", "junk.pgm", 7, None]),
}


@pytest.mark.parametrize("broken", [None, *BROKEN_MAP])
@given(
    meta=VALID_MAP,
    data=st.data(),
    pixels=st.lists(
        st.lists(st.integers(0, 255), min_size=2, max_size=12), min_size=2, max_size=12
    ),
)
@FUZZ
def test_a_map_file_loads_or_is_refused_naming_it(broken, meta, data, pixels):
    """A map YAML with one key given any value, and any image: a map whose values are all in
    range, or a MapFileError naming the file; never another exception."""
    import tempfile
    from pathlib import Path

    import numpy as np
    import yaml
    from PIL import Image

    from gdrl.world.ros_map import MapFileError, load_ros_map

    if broken is not None:
        meta = {**meta, broken: data.draw(BROKEN_MAP[broken], label=broken)}
    width = min(len(row) for row in pixels)
    image = np.array([row[:width] for row in pixels], dtype=np.uint8)
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        Image.fromarray(image, mode="L").save(folder / "map.pgm")
        (folder / "junk.pgm").write_bytes(b"P5 not an image")
        path = folder / "map.yaml"
        path.write_text(yaml.safe_dump(meta))
        try:
            loaded = load_ros_map(path)
        except MapFileError as err:
            assert str(folder) in str(err) and "\n" not in str(err), err
            event(f"refused: {str(err).split(': ', 1)[1].replace(str(folder), '')[:40]}")
            return
    event("loaded")
    assert 0 < loaded.resolution < math.inf and all(map(math.isfinite, loaded.origin))
    assert loaded.occupied.shape == image.shape and min(image.shape) >= 2
