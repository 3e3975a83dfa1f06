"""GuideDogEnv: specs, batching, resets, termination, reward terms, observations, bad input."""

from __future__ import annotations

import math

import pytest
import torch
from torchrl.envs.utils import check_env_specs

import gdrl
from gdrl.baselines import PursuitPolicy
from gdrl.envs.rewards import REWARD_TERMS, register_reward_term
from tests.conftest import room_image as room
from tests.conftest import write_ros_map

SMALL = dict(pool_size=6)


@pytest.mark.parametrize("observation", ["vector", "frames"])
@pytest.mark.parametrize("batch", [1, 5])
def test_specs_and_rollout_shapes(observation, batch):
    env = gdrl.make_env(batch_size=[batch], observation=observation, frame_stack=3, **SMALL)
    check_env_specs(env)
    td = env.rollout(7, break_when_any_done=False)
    assert td.batch_size == (batch, 7)
    nxt = td["next"]
    assert nxt["robot_pose"].shape == (batch, 7, 3)
    assert nxt["follower_pose"].shape == (batch, 7, 3)
    assert nxt["lidar_ranges"].shape == (batch, 7, 64)
    assert nxt["collision", "robot"].shape == (batch, 7, 1)
    assert nxt["collision", "follower"].dtype == torch.bool
    assert set(nxt["reward_terms"].keys()) >= {
        "speed",
        "robot_collision",
        "follower_collision",
        "heading",
        "target_reached",
        "goal_reached",
        "progress",
    }
    if observation == "vector":
        assert nxt["observation"].shape == (batch, 7, 71)
        assert nxt["observation"].abs().max() <= 1.0
    else:
        assert nxt["pixels"].shape == (batch, 7, 1, 64, 64) and nxt["pixels"].dtype == torch.uint8
        stack = nxt["pixels_stack"]
        assert stack.shape == (batch, 7, 3, 64, 64)
        assert torch.equal(stack[:, -1, -1], nxt["pixels"][:, -1, 0])  # newest frame last


def test_reward_is_weighted_sum_of_terms():
    env = gdrl.GuideDogEnv(batch_size=[8], **SMALL)
    td = env.rollout(30, break_when_any_done=False)
    weights = env.reward_config.weights
    total = sum(w * td["next", "reward_terms", k] for k, w in weights.items())
    assert torch.allclose(td["next", "reward"], total, atol=1e-6)


def test_follower_pose_ground_truth_is_kinematics_of_robot_pose():
    env = gdrl.GuideDogEnv(batch_size=[4], **SMALL)
    td = env.rollout(20, break_when_any_done=False)["next"]
    robot, follower = td["robot_pose"], td["follower_pose"]
    hitch = robot[..., :2] - 0.35 * torch.stack((robot[..., 2].cos(), robot[..., 2].sin()), -1)
    assert torch.allclose((hitch - follower[..., :2]).norm(dim=-1), torch.tensor(1.5), atol=1e-5)
    phi = torch.remainder(robot[..., 2] - follower[..., 2] + math.pi, 2 * math.pi) - math.pi
    assert torch.allclose(phi, td["hitch_angle"][..., 0], atol=1e-5)


def test_partial_reset_starts_a_new_episode_from_the_pool():
    env = gdrl.GuideDogEnv(batch_size=[16], max_steps=5, **SMALL)
    td = env.reset()
    for _ in range(5):
        td["action"] = env.action_spec.rand()
        stepped, td = env.step_and_maybe_reset(td)
    assert stepped["next", "done"].all()  # the time limit
    assert stepped["next", "truncated"].all() and not stepped["next", "terminated"].any()
    episodes = td["episode_index"][:, 0]
    assert torch.allclose(td["robot_pose"], env.pool.start[episodes])
    assert not td["done"].any()


def test_only_finished_worlds_are_reset():
    env = gdrl.GuideDogEnv(batch_size=[4], **SMALL)
    td = env.reset()
    td["action"] = torch.full((4,), 3)
    stepped, _ = env.step_and_maybe_reset(td)
    before = stepped["next", "robot_pose"].clone()
    reset = torch.tensor([[True], [False], [True], [False]])
    out = env.reset(stepped["next"].clone().set("_reset", reset))
    assert torch.allclose(out["robot_pose"][[1, 3]], before[[1, 3]])
    assert torch.allclose(
        out["robot_pose"][[0, 2]], env.pool.start[out["episode_index"][[0, 2], 0]]
    )
    # and the env's own state agrees: stepping world 1 continues from where it was
    assert torch.allclose(env._state[[1, 3], :3], before[[1, 3]])


def test_reset_into_chosen_episodes():
    from tensordict import TensorDict

    env = gdrl.GuideDogEnv(batch_size=[4], **SMALL)
    td = env.reset(TensorDict(start_episode=torch.tensor([[5], [0], [3], [3]]), batch_size=[4]))
    assert td["episode_index"].flatten().tolist() == [5, 0, 3, 3]
    assert torch.allclose(td["robot_pose"], env.pool.start[[5, 0, 3, 3]])
    # a step's output passed back to reset draws new episodes: its episode_index is not an input
    stepped = env.step(td.exclude("start_episode").set("action", torch.ones(4, dtype=torch.long)))
    again = env.reset(stepped["next"].clone())
    assert again["episode_index"].flatten().tolist() != [5, 0, 3, 3]


def test_seeding_is_reproducible():
    def run(seed, scenario_seed=None):
        env = gdrl.GuideDogEnv(batch_size=[4], seed=seed, scenario_seed=scenario_seed, **SMALL)
        return env.rollout(20, PursuitPolicy(env.action_set), break_when_any_done=False)["next"]

    a, b = run(3), run(3)
    assert torch.equal(a["observation"], b["observation"])
    # another env seed on the same maps: other episode draws and sensor noise
    c = run(4, scenario_seed=3)
    assert not torch.equal(a["observation"], c["observation"])


def test_speed_and_heading_terms_known_values():
    env = gdrl.GuideDogEnv(batch_size=[4], **SMALL)
    td = env.reset()
    for _ in range(4):  # FASTER x4: 0.12 -> 0.36 m/s in 0.24 m/s steps limited by max_accel
        td["action"] = torch.full((4,), 3)
        td = env.step(td)["next"]
    assert td["speed"].flatten().tolist() == pytest.approx([0.36] * 4)
    assert td["reward_terms", "speed"].flatten().tolist() == pytest.approx([1.0] * 4)
    pose, target = td["robot_pose"], td["local_target"]
    angle = torch.atan2(target[:, 1] - pose[:, 1], target[:, 0] - pose[:, 0]) - pose[:, 2]
    assert torch.allclose(td["reward_terms", "heading"][:, 0], torch.cos(angle), atol=1e-5)


def test_robot_only_records_follower_collisions_without_ending_paper_ends_them():
    # The scripted pursuit policy ignores the follower: its follower cuts corners into obstacles.
    results = {}
    for reward in ("paper", "robot_only"):
        cfg = {"weights": dict(gdrl.envs.rewards.RewardConfig().weights)}
        if reward == "robot_only":
            cfg["weights"]["follower_collision"] = 0.0
            cfg["weights"]["follower_in_margin"] = 0.0
            cfg["terminate_on_follower_collision"] = False
        env = gdrl.GuideDogEnv(
            batch_size=[32], pool_size=32, scenario="corridor", seed=1, reward=cfg
        )
        td = env.rollout(200, PursuitPolicy(env.action_set), break_when_any_done=False)["next"]
        results[reward] = td
    paper, robot_only = results["paper"], results["robot_only"]
    hit = robot_only["collision", "follower"] & ~robot_only["collision", "robot"]
    assert hit.any(), "the pursuit policy should drag its follower into an obstacle"
    assert (~robot_only["done"][hit]).any()  # it goes on
    assert (robot_only["reward_terms", "follower_collision"][hit] == 1).all()
    assert robot_only["reward"][hit].max() > -0.5  # and costs nothing
    paper_hit = paper["collision", "follower"]
    assert paper_hit.any() and paper["terminated"][paper_hit].all()


def test_margin_terms_follow_the_inflated_zone():
    env = gdrl.GuideDogEnv(batch_size=[16], pool_size=16, scenario="corridor", seed=2)
    td = env.rollout(60, PursuitPolicy(env.action_set), break_when_any_done=False)["next"]
    grids, maps = env.pool.grids, td["map_index"][..., 0].reshape(-1)
    robot, follower = td["robot_pose"].reshape(-1, 3), td["follower_pose"].reshape(-1, 3)
    state = torch.cat((robot, follower[:, 2:3]), dim=-1)
    in_robot, in_follower = env.pair.collisions(grids, maps, state, inflated=True)
    hit_robot, hit_follower = env.pair.collisions(grids, maps, state)
    for name, expected in (("robot_in_margin", in_robot), ("follower_in_margin", in_follower)):
        assert torch.equal(td["reward_terms", name].reshape(-1), expected.float())
    assert (in_robot | ~hit_robot).all() and (
        in_follower | ~hit_follower
    ).all()  # contact => margin
    assert 0 < (in_robot | in_follower).float().mean() < 1  # the pursuit enters margins, not always


def test_hitch_margin_term_known_values():
    from types import SimpleNamespace

    term = REWARD_TERMS["hitch_in_margin"]
    hitch = torch.tensor([0.99, 1.01, -1.2, 1.4, -0.2])
    ctx = SimpleNamespace(hitch_angle=hitch, max_hitch_angle=1.35, speed=torch.zeros(5))
    assert term(ctx).tolist() == [0.0, 1.0, 1.0, 1.0, 0.0]  # from 1.35 - 0.35 rad on, both sides
    ctx.max_hitch_angle = 0.2  # a limit below the margin: from 0 rad on, straight excluded
    assert term(ctx).tolist() == [1.0, 1.0, 1.0, 1.0, 1.0]
    ctx.hitch_angle = torch.tensor([0.0, 0.01, -0.01, 0.0, 0.0])
    assert term(ctx).tolist() == [0.0, 1.0, 1.0, 0.0, 0.0]
    ctx.max_hitch_angle = None  # a context without the limit: never
    assert term(ctx).tolist() == [0.0] * 5


def test_hitch_margin_term_follows_the_pair_and_warns_before_the_jackknife():
    robot_only = {"weights": {"jackknife": 0.0}, "terminate_on_jackknife": False}
    env = gdrl.GuideDogEnv(batch_size=[16], pool_size=16, seed=3, reward=robot_only)
    td = env.rollout(80, env.rand_action, break_when_any_done=False)["next"]
    robot, follower = td["robot_pose"].reshape(-1, 3), td["follower_pose"].reshape(-1, 3)
    hitch = torch.remainder(robot[:, 2] - follower[:, 2] + math.pi, 2 * math.pi) - math.pi
    expected = hitch.abs() > env.robot.max_hitch_angle - 0.35
    term = td["reward_terms", "hitch_in_margin"].reshape(-1)
    assert torch.equal(term, expected.float())
    assert 0 < expected.float().mean() < 1  # random turns enter the margin, not always
    jackknife = td["collision", "jackknife"].reshape(-1)
    assert jackknife.any() and (term[jackknife] == 1).all()  # a jackknife is in the margin


def test_goal_reached_is_success_and_terminates(tmp_path):
    path = write_ros_map(tmp_path, room(), resolution=0.1)
    env = gdrl.GuideDogEnv(
        batch_size=[1], scenario="map", map_file=path, start=[3.0, 2.0, 0.0], goal=[8.0, 2.0]
    )
    td = env.rollout(100, PursuitPolicy(env.action_set))
    last = td[0, -1]["next"]
    assert last["success"].item() and last["terminated"].item()
    assert last["reward_terms", "goal_reached"].item() == 1.0
    assert (last["robot_pose"][:2] - torch.tensor([8.0, 2.0])).norm() <= env.target_radius
    # every local target, the goal (the last one) included, was reached once
    assert td["next", "reward_terms", "target_reached"].sum() == env.pool.num_targets[0]


def test_frames_show_follower_behind_and_obstacles():
    env = gdrl.GuideDogEnv(
        batch_size=[2], observation="frames", frame_size=64, frame_extent=12.8, **SMALL
    )
    td = env.reset()
    img = td["pixels"][0, 0]
    # the follower straight behind: 1.85 m (9.25 px of 0.2 m) below the centre row 32
    assert (img[40:43, 30:34] == 128).sum() >= 5  # a disc of radius 0.25 m = 1.25 px
    assert (img == 128).sum() == (img[40:43, 30:34] == 128).sum()
    assert not (img[:32] == 128).any()  # and nowhere ahead
    assert (img == 255).any() and (img == 64).any()


def test_custom_reward_term_by_registry_and_by_config():
    @register_reward_term("near_wall")
    def near_wall(ctx):
        return (ctx.lidar_ranges.min(dim=-1).values < 0.5).float()

    try:
        env = gdrl.GuideDogEnv(batch_size=[2], reward={"weights": {"near_wall": -0.3}}, **SMALL)
        td = env.rollout(3)
        assert ("reward_terms", "near_wall") in td["next"].keys(True)
        assert torch.allclose(td["next", "reward"], -0.3 * td["next", "reward_terms", "near_wall"])
    finally:
        REWARD_TERMS.pop("near_wall")
    cfg = {
        "env": {"batch_size": [2], **SMALL},
        "reward": {
            "weights": {"wiggle": 2.0},
            "custom_terms": {
                "wiggle": {"_target_": "tests.test_env.wiggle_term", "_partial_": True}
            },
        },
    }
    env = gdrl.make_env(cfg)
    td = env.rollout(3)
    assert torch.allclose(td["next", "reward"], 2.0 * td["next", "turn_rate"].abs())


def wiggle_term(ctx):
    return ctx.turn_rate.abs()


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(scenario="maze"), "unknown scenario"),
        (dict(observation="rgb"), "env.observation"),
        (dict(actions={"kind": "joystick"}), "actions.kind"),
        (dict(actions={"turn_model": "arc", "turn_radius": 1.0}), "jackknife"),
        (dict(actions={"turn_model": "spin"}), "env.actions.turn_model"),
        (dict(actions={"turn_rate": 2.0}), "env.actions.turn_rate"),
        (dict(robot={"max_hitch_angle": 4.0}), "env.robot.max_hitch_angle"),
        (dict(actions={"target_speeds": [0.2, 0.5]}), "target_speeds"),
        (dict(frame_stack=0), "frame_stack"),
        (dict(observed_targets=0), "env.observed_targets"),
        (dict(start_clearance="loose"), "env.start_clearance"),
        (dict(dt=2.0), "tunnelling"),
        (dict(batch_size=[0]), "batch_size"),
        (dict(robot={"cane_length": 0.1, "hitch_offset": 0.0}), "cane_length"),
        (dict(robot={"cane_lenght": 1.5}), "unknown key"),
        (dict(lidar={"beams": 0}), "env.lidar"),
        (dict(reward={"weights": {"speeed": 1.0}}), "unknown term"),
        (dict(reward={"weights": {"speed": "high"}}), "reward.weights.speed"),
        (dict(map_file="x.yaml"), "scenario=map only"),
        (dict(observation="frames", frame_extent=3.0), "too long for env.frame_extent"),
    ],
)
def test_bad_settings_name_the_setting(kwargs, message):
    kwargs = {**SMALL, **kwargs}
    with pytest.raises((ValueError, TypeError), match=message):
        gdrl.GuideDogEnv(batch_size=kwargs.pop("batch_size", [2]), **kwargs)


def test_the_vector_observation_can_hold_the_next_local_targets():
    """observed_targets=3: after the current target's (cos, sin, distance), the next two's, in
    the robot frame; past the last target, the goal again."""
    env = gdrl.GuideDogEnv(batch_size=[4], observed_targets=3, **SMALL)
    beams = env.config.lidar.beams
    td = env.reset()
    obs = td["observation"]
    assert (
        obs.shape == (4, beams + 7 + 6)
        and env.observation_spec["observation"].shape[-1] == obs.shape[-1]
    )
    one = gdrl.GuideDogEnv(batch_size=[4], **SMALL).reset()["observation"]
    assert torch.equal(obs[:, : beams + 7], one)  # the first target as with one
    pose, episode = td["robot_pose"], td["episode_index"][:, 0]
    count = env.pool.num_targets[episode]
    for k in (1, 2):
        index = torch.minimum(torch.full_like(count, k), count - 1)
        delta = env.pool.targets[episode, index] - pose[:, :2]
        heading = torch.atan2(delta[:, 1], delta[:, 0]) - pose[:, 2]
        at = beams + 7 + 3 * (k - 1)
        assert torch.allclose(obs[:, at], torch.cos(heading), atol=1e-5)
        assert torch.allclose(obs[:, at + 1], torch.sin(heading), atol=1e-5)
        scale = env.config.lidar.obs_range
        assert torch.allclose(obs[:, at + 2], (delta.norm(dim=-1) / scale).clamp(max=1), atol=1e-5)


def test_vector_clearance_reads_the_followers_gap_off_the_scan():
    """8 beams, all at 10 m but the one behind (beam 4) at 2.6 m: its return at (-2.6, 0) is
    0.75 m from the follower straight behind at (-1.85, 0), a gap of 0.5 m past its 0.25 m
    disc, to the follower's rear (direction (-1, 0))."""
    from gdrl.envs.observations import Percept

    env = gdrl.GuideDogEnv(
        batch_size=[1], observation="vector_clearance", lidar={"beams": 8}, **SMALL
    )
    check_env_specs(env)
    ranges = torch.full((1, 8), 10.0)
    ranges[0, 4] = 2.6
    follower = torch.tensor([[-1.85, 0.0]])
    zero = torch.zeros(1)
    percept = Percept(ranges, follower, torch.tensor([[3.0, 0.0]]), zero, zero)
    obs = env.observation_type.observe(percept)["observation"][0]
    assert obs.shape == (8 + 7 + 3,)
    assert obs[-3].item() == pytest.approx(0.5 / env.config.lidar.obs_range, abs=1e-6)
    assert obs[-2:].tolist() == pytest.approx([-1.0, 0.0], abs=1e-6)


def test_missing_map_file_names_it():
    with pytest.raises(ValueError, match="nowhere.yaml"):
        gdrl.GuideDogEnv(batch_size=[1], scenario="map", map_file="/nowhere.yaml")


@pytest.mark.gpu
def test_runs_on_cuda():
    env = gdrl.make_env(batch_size=[8], device="cuda", observation="frames", **SMALL)
    check_env_specs(env)
    td = env.rollout(5)
    assert td["next", "pixels"].device.type == "cuda"


def test_a_new_observation_is_a_registered_class():
    """An observation kind is a class with its specs and observe(); the step is untouched."""
    from torchrl.data import Bounded

    from gdrl.envs.observations import OBSERVATION_TYPES, ObservationType, register_observation

    @register_observation("ranges_only")
    class RangesOnly(ObservationType):
        def specs(self, batch_size):
            lidar = self.config.lidar
            shape = (*batch_size, lidar.beams)
            return {"observation": Bounded(0.0, lidar.max_range, shape, device=self.device)}

        def observe(self, percept):
            return {"observation": percept.lidar_ranges}

    @register_observation("one_row")  # a bug: one row for the whole batch
    class OneRow(RangesOnly):
        def observe(self, percept):
            return {"observation": percept.lidar_ranges[:1]}

    try:
        env = gdrl.GuideDogEnv(batch_size=[2], observation="ranges_only", **SMALL)
        check_env_specs(env)
        td = env.rollout(3)
        assert torch.equal(td["next", "observation"], td["next", "lidar_ranges"])
        with pytest.raises(RuntimeError, match="batch dimension mismatch"):  # at the first reset
            gdrl.GuideDogEnv(batch_size=[2], observation="one_row", **SMALL).reset()
    finally:
        OBSERVATION_TYPES.pop("ranges_only")
        OBSERVATION_TYPES.pop("one_row")
    with pytest.raises(ValueError, match="env.observation: unknown observation 'ranges_only'"):
        gdrl.GuideDogEnv(batch_size=[2], observation="ranges_only", **SMALL)
