"""Follower models and actuation/sensing perturbations: known answers in closed form."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import torch

import gdrl
from gdrl.sim import kinematics
from gdrl.sim.followers import (
    CompliantConfig,
    FollowerConfig,
    LeashConfig,
    WalkerConfig,
    cane_points,
    make_follower,
)
from gdrl.sim.perturbations import PerturbationConfig, Perturbations
from gdrl.sim.robot import GuidePair, RobotConfig

ROBOT = RobotConfig()
ALL = torch.ones(1, dtype=torch.bool)


def _person(**cfg):
    model = make_follower(FollowerConfig(**cfg), ROBOT, 1, "cpu")
    return model


def _drive(state, steps, v=0.36, omega=0.0):
    """Pair states of the rigid trailer, ``steps + 1`` of them, at speed ``v``."""
    states = [state]
    for _ in range(steps):
        states.append(
            kinematics.step(states[-1], v, omega, 0.5, cane_length=1.5, hitch_offset=ROBOT.hitch)
        )
    return states


def test_rigid_model_is_the_cane():
    state = torch.tensor([[1.0, 2.0, 0.3, -0.2]])
    pose = _person(model="rigid").pose(state)
    assert torch.allclose(pose, GuidePair(ROBOT, spacing=0.1).follower_pose(state))


@pytest.mark.parametrize("axis, stiffness", [(0, 600.0), (1, 300.0)])
def test_compliant_person_rings_down_as_a_damped_oscillator(axis, stiffness):
    """Known answer: the robot standing, the person displaced by e0 along (0) or across (1) the
    cane and let go: e(t) = e0 exp(-zeta w t) (cos wd t + zeta / sqrt(1 - zeta^2) sin wd t)."""
    person = _person(model="compliant", compliant=CompliantConfig(stiffness=(600.0, 300.0)))
    state = torch.zeros(1, 4)
    person.reset(ALL, state, torch.zeros(1), None)
    e0, zeta, w = 0.1, 0.7, math.sqrt(stiffness / 70.0)
    wd = w * math.sqrt(1 - zeta**2)
    person.position = person.position + torch.tensor([[e0, 0.0] if axis == 0 else [0.0, e0]])
    for k in range(1, 7):
        person.step(state, state, 0.5, None)
        t = 0.5 * k
        expected = (
            e0
            * math.exp(-zeta * w * t)
            * (math.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * math.sin(wd * t))
        )
        got = (person.position - person.reference(state))[0, axis].item()
        assert got == pytest.approx(expected, abs=1e-5)


def test_compliant_person_walking_with_the_cane_stays_on_it():
    """A person started on the rigid pose at the pair's speed stays on it on a straight walk."""
    person = _person(model="compliant")
    states = _drive(torch.zeros(1, 4), 10)
    person.reset(ALL, states[0], torch.tensor([0.36]), None)
    for before, after in itertools.pairwise(states):
        person.step(before, after, 0.5, None)
    assert torch.allclose(person.position, person.reference(states[-1]), atol=1e-5)


def test_taut_leash_is_the_trailer():
    """Known answer: a leash the person never walks up (speed 0) stays taut, and its person
    follows the rigid cane's tractrix, to within O(substep) (1.5 mm at 8 substeps)."""
    person = _person(model="leash", leash=LeashConfig(walking_speed=0.0))
    states = _drive(torch.tensor([[0.0, 0.0, 0.0, 0.6]]), 20)
    person.reset(ALL, states[0], torch.zeros(1), None)
    person.position = person.reference(states[0])  # the hitch angle of 0.6 rad, not straight
    for before, after in itertools.pairwise(states):
        person.step(before, after, 0.5, None)
    assert (person.position - person.reference(states[-1])).norm() < 3e-3
    hitch = kinematics.hitch_position(states[-1], hitch_offset=ROBOT.hitch)
    assert (hitch - person.position).norm().item() == pytest.approx(1.5, abs=1e-5)


def test_slack_leash_person_walks_up_at_their_pace_and_stops():
    """The robot standing: the person closes the gap at walking_speed until cane_length - slack."""
    person = _person(model="leash", leash=LeashConfig(slack=0.3, walking_speed=0.4))
    state = torch.zeros(1, 4)
    person.reset(ALL, state, torch.zeros(1), None)
    hitch = kinematics.hitch_position(state, hitch_offset=ROBOT.hitch)
    person.step(state, state, 0.5, None)
    assert (hitch - person.position).norm().item() == pytest.approx(1.5 - 0.2, abs=1e-6)
    for _ in range(3):
        person.step(state, state, 0.5, None)
    assert (hitch - person.position).norm().item() == pytest.approx(1.2, abs=1e-6)


def test_walker_lags_a_steady_walk_by_speed_times_lag():
    """Known answer: a first-order lag behind a reference moving at v trails it by v tau."""
    walker = WalkerConfig(reaction_lag=0.4, sway_amplitude=0.0)
    person = _person(model="walker", walker=walker)
    states = _drive(torch.zeros(1, 4), 30)
    person.reset(ALL, states[0], torch.tensor([0.36]), None)
    for before, after in itertools.pairwise(states):
        person.step(before, after, 0.5, None)
    lag = person.reference(states[-1]) - person.position
    assert lag[0, 0].item() == pytest.approx(0.36 * 0.4, abs=1e-4)
    assert abs(lag[0, 1].item()) < 1e-6


def test_walker_is_no_faster_than_their_top_speed_and_sways_sideways():
    person = _person(model="walker", walker=WalkerConfig(top_speed=0.2, sway_amplitude=0.0))
    states = _drive(torch.zeros(1, 4), 6)
    person.reset(ALL, states[0], torch.zeros(1), None)
    moves = []
    for before, after in itertools.pairwise(states):
        start = person.position.clone()
        person.step(before, after, 0.5, None)
        moves.append((person.position - start).norm().item())
    assert max(moves) == pytest.approx(0.2 * 0.5, abs=1e-6)  # falling behind a 0.36 m/s robot
    assert moves[-1] == pytest.approx(0.1, abs=1e-6)
    person = _person(model="walker", walker=WalkerConfig(reaction_lag=0.4, sway_amplitude=0.0))
    state = torch.zeros(1, 4)
    person.reset(ALL, state, torch.zeros(1), None)
    person.lagged = person.lagged + torch.tensor([[0.0, 0.2]])  # let go 0.2 m off the pose
    person.step(state, state, 0.5, None)  # the robot standing: exp(-t / tau) of the gap is left
    gap = (person.position - person.reference(state))[0, 1].item()
    assert gap == pytest.approx(0.2 * math.exp(-0.5 / 0.4), abs=1e-6)
    sway = WalkerConfig(sway_amplitude=0.05, sway_frequency=0.5)
    person = _person(model="walker", walker=sway)
    state = torch.zeros(1, 4)
    person.reset(ALL, state, torch.zeros(1), torch.Generator().manual_seed(0))
    phase = person.phase.item()
    person.step(state, state, 0.5, None)  # robot standing: only the sway moves the person
    expected = 0.05 * math.sin(2 * math.pi * 0.5 * 0.5 + phase)
    assert person.position[0, 1].item() == pytest.approx(expected, abs=1e-6)


def test_mixed_draws_a_model_per_world():
    person = make_follower(FollowerConfig(model="mixed"), ROBOT, 256, "cpu")
    state = torch.zeros(256, 4)
    person.reset(torch.ones(256, dtype=torch.bool), state, torch.zeros(256), torch.Generator())
    assert set(person.choice.tolist()) == {0, 1, 2, 3}
    for _ in range(4):
        person.step(state, state, 0.5, None)
    # the robot standing: the leash's people walked up, the walkers swayed, the others stayed
    hitch = kinematics.hitch_position(state, hitch_offset=ROBOT.hitch)
    pose = person.pose(state)
    gap = (hitch - pose[:, :2]).norm(dim=-1)
    rigid, compliant, leash, walker = (person.choice == k for k in range(4))
    assert torch.allclose(gap[leash], torch.tensor(1.2))
    assert torch.allclose(gap[rigid | compliant], torch.tensor(1.5))
    sideways = pose[walker, 1].abs()
    assert (sideways <= 0.03 + 1e-6).all() and (sideways > 1e-4).any()


def test_cane_runs_from_the_hitch_to_the_persons_rim():
    pair = GuidePair(ROBOT, spacing=0.1)
    state = torch.zeros(1, 4)
    rigid = cane_points(pair, state)
    assert torch.allclose(cane_points(pair, state, pair.follower_pose(state)[:, :2]), rigid)
    near = torch.tensor([[-ROBOT.hitch - 0.8, 0.0]])  # a person 0.8 m behind the hitch
    points = cane_points(pair, state, near)[0]
    assert points[:, 0].max().item() == pytest.approx(-ROBOT.hitch)
    assert points[:, 0].min().item() == pytest.approx(-ROBOT.hitch - 0.8 + 0.25)


def test_cane_of_a_person_who_walked_up_misses_a_wall_the_rigid_cane_hits():
    """Known answer: a wall cell 1.0-1.2 m behind the hitch, beside the line of a cane bent at
    the hitch: the rigid cane (to 1.25 m) crosses it, the cane of a person 0.8 m away does not."""
    from gdrl.safety import cane_contacts
    from tests.conftest import stack

    grid = np.zeros((40, 40), dtype=bool)
    grid[19:21, 2:4] = True  # x in [0.4, 0.8), y in [3.8, 4.2) of a 0.2 m grid
    grids = stack(grid)
    pair = GuidePair(ROBOT, spacing=0.1)
    state = torch.tensor([[0.35 + 0.4 + 1.0, 4.0, 0.0, 0.0]])  # hitch 1.0-1.4 m ahead of it
    index = torch.zeros(1, dtype=torch.long)
    assert cane_contacts(pair, grids, index, state)["obstacle"].item()
    person = torch.tensor([[state[0, 0].item() - 0.35 - 0.8, 4.0]])
    assert not cane_contacts(pair, grids, index, state, follower_xy=person)["obstacle"].item()


def test_latency_holds_commands_back_by_whole_steps():
    cfg = PerturbationConfig(latency=(2, 2))
    faults = Perturbations(cfg, 1, idle_action=1, device="cpu")
    faults.reset(ALL, torch.Generator())
    applied = [faults.delayed(torch.tensor([a])).item() for a in (3, 0, 2, 4)]
    assert applied == [1, 1, 3, 0]


def test_wheel_slip_moves_the_pair_by_the_gain_and_faults_reach_the_scan():
    nominal = gdrl.GuideDogEnv(batch_size=[4], pool_size=4, seed=1)
    slipping = gdrl.GuideDogEnv(
        batch_size=[4], pool_size=4, seed=1, perturbations={"speed_gain": [0.5, 0.5]}
    )
    moved = []
    for env in (nominal, slipping):
        td = env.rollout(3, lambda td: td.set("action", torch.ones(4, dtype=torch.long)))
        moved.append(
            (td["next", "robot_pose"][:, -1, :2] - td["robot_pose"][:, 0, :2]).norm(dim=-1)
        )
    assert torch.allclose(moved[1], 0.5 * moved[0], atol=1e-5)
    blind = gdrl.GuideDogEnv(batch_size=[4], pool_size=4, perturbations={"lidar_dropout": [1, 1]})
    assert (blind.reset()["lidar_ranges"] == blind.lidar.max_range).all()
    seen = blind.rollout(3, break_when_any_done=False)["next", "lidar_ranges"]
    assert (seen == blind.lidar.max_range).all()  # every step's scan, not the start's alone


def test_turn_slip_turns_the_robot_by_the_gain():
    left = lambda td: td.set("action", torch.zeros(4, dtype=torch.long))  # noqa: E731
    turned = []
    for gain in (1.0, 0.5):
        env = gdrl.GuideDogEnv(
            batch_size=[4], pool_size=4, seed=1, perturbations={"turn_gain": [gain, gain]}
        )
        td = env.rollout(2, left)
        change = td["next", "robot_pose"][:, -1, 2] - td["robot_pose"][:, 0, 2]
        turned.append(kinematics.wrap_angle(change))
    assert (turned[0].abs() > 0.1).all()
    assert torch.allclose(turned[1], 0.5 * turned[0], atol=1e-5)


def test_a_partial_reset_leaves_the_other_worlds_person_and_faults_alone():
    from tensordict import TensorDict

    faults = {"latency": [0, 2], "speed_gain": [0.7, 1.0], "cane_bias": [-0.1, 0.1]}
    env = gdrl.GuideDogEnv(
        batch_size=[8], pool_size=8, follower={"model": "mixed"}, perturbations=faults
    )
    td = env.rollout(4, break_when_any_done=False)
    kept = torch.arange(8) >= 4
    person = env.follower.pose(env._state)[kept].clone()
    choice, bias = env.follower.choice[kept].clone(), env.perturb.cane_bias[kept].clone()
    env.reset(TensorDict({"_reset": (~kept).view(-1, 1)}, [8]))
    assert torch.equal(env.follower.pose(env._state)[kept], person)
    assert torch.equal(env.follower.choice[kept], choice)
    assert torch.equal(env.perturb.cane_bias[kept], bias)
    assert td is not None


def test_lidar_faults_drop_beams_or_echo_short_never_both():
    truth = torch.full((64, 32), 5.0)
    faults = Perturbations(
        PerturbationConfig(lidar_dropout=(0.25, 0.25), lidar_spurious=(0.5, 0.5)), 64, 1, "cpu"
    )
    faults.reset(torch.ones(64, dtype=torch.bool), torch.Generator().manual_seed(0))
    seen = faults.scan(truth, 10.0, torch.Generator().manual_seed(1))
    lost, echo = seen == 10.0, seen < 5.0
    assert not (lost & echo).any() and ((seen == 5.0) | lost | echo).all()
    assert lost.float().mean().item() == pytest.approx(0.25, abs=0.02)
    assert echo.float().mean().item() == pytest.approx(0.5, abs=0.02)
    assert seen[echo].mean().item() == pytest.approx(2.5, abs=0.1)  # uniform below the truth
    assert seen[echo].min().item() < 0.1 and seen[echo].max().item() > 4.9
    clean = Perturbations(PerturbationConfig(latency=(1, 1)), 64, 1, "cpu")
    clean.reset(torch.ones(64, dtype=torch.bool), torch.Generator())
    assert torch.equal(clean.scan(truth, 10.0, torch.Generator()), truth)


def test_cane_bias_shifts_the_sensed_follower():
    kw = dict(batch_size=[2], pool_size=2, seed=0, cane_sensor={"noise_std": 0.0})
    plain = gdrl.GuideDogEnv(**kw)
    biased = gdrl.GuideDogEnv(**kw, perturbations={"cane_bias": [0.1, 0.1]})
    phi = plain.reset()["hitch_angle"][:, 0]
    biased.reset()  # draws the bias of each world
    sensed = biased._percept(phi).follower
    h, length = ROBOT.hitch, ROBOT.cane_length
    expected = torch.stack((-h - length * torch.cos(phi + 0.1), length * torch.sin(phi + 0.1)), -1)
    assert torch.allclose(sensed, expected, atol=1e-6)


def test_env_reports_the_models_person_and_the_hitch_angle_to_them():
    env = gdrl.GuideDogEnv(batch_size=[8], pool_size=8, follower={"model": "walker"})
    td = env.rollout(10, break_when_any_done=False)["next"]
    pose, follower = td["robot_pose"], td["follower_pose"]
    assert not torch.allclose(
        follower[..., :2],
        env.pair.follower_pose(torch.cat((pose, follower[..., 2:]), -1).reshape(-1, 4))[
            :, :2
        ].reshape(8, 10, 2),
        atol=1e-3,
    )
    hitch = kinematics.wrap_angle(pose[..., 2] - follower[..., 2])
    assert torch.allclose(td["hitch_angle"][..., 0], hitch, atol=1e-6)


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"follower": {"model": "trailer"}}, "follower.model"),
        ({"follower": {"model": "mixed", "mixture": ["mixed"]}}, "mixture"),
        ({"perturbations": {"latency": [2, 1]}}, "latency"),
        ({"perturbations": {"latency": [0.5, 1]}}, "whole steps"),
        ({"perturbations": {"lidar_dropout": [0, 0.6], "lidar_spurious": [0, 0.5]}}, "sum"),
        ({"perturbations": {"speed_gain": [1.0, 3.0]}}, "tunnelling"),
        ({"follower": {"model": "walker", "walker": {"top_speed": 2.0}}}, "walker.top_speed"),
        ({"follower": {"model": "mixed", "leash": {"slack": 0.5}}}, "leash.slack"),
        ({"follower": {"mixture": ["nonsense"]}}, "mixture"),
        ({"perturbations": {"speed_gain": [0, 1]}}, "speed_gain"),
        ({"follower": {"model": "leash"}, "pedestrians": {"count": 2}}, "rigid"),
        ({"follower": {"model": "compliant", "compliant": {"mass": 0}}}, "mass"),
    ],
)
def test_bad_follower_and_fault_settings_are_refused(overrides, message):
    with pytest.raises(ValueError, match=message):
        gdrl.GuideDogEnv(batch_size=[2], pool_size=2, **overrides)


def _cane_cases(env):
    """Random poses on ``env``'s first map with a person 0.7-1.3 m from the hitch (a leash
    walked up): ``state``, the person ``near``, and the poses where robot and person are clear
    and the rigid cane touches but theirs does not (``missed``), or theirs touches (``touched``)."""
    from gdrl.safety import cane_contacts

    g = torch.Generator().manual_seed(0)
    x0, x1, y0, y1 = env.pool.grids.extent
    n = 20000
    state = torch.stack(
        (x0 + (x1 - x0) * torch.rand(n, generator=g), y0 + (y1 - y0) * torch.rand(n, generator=g),
         2 * math.pi * torch.rand(n, generator=g), torch.zeros(n)), dim=-1,
    )  # fmt: skip
    state[:, 3] = state[:, 2] + 2.4 * (torch.rand(n, generator=g) - 0.5)  # hitch angles +-1.2
    hitch = kinematics.hitch_position(state, hitch_offset=ROBOT.hitch)
    cane = torch.stack((torch.cos(state[:, 3]), torch.sin(state[:, 3])), dim=-1)
    near = hitch - (0.7 + 0.6 * torch.rand(n, 1, generator=g)) * cane
    maps, grids = torch.zeros(n, dtype=torch.long), env.pool.grids
    bodies = GuidePair(ROBOT, spacing=env.config.resolution / 2)  # the robot and the person
    walked = bodies.contacts(grids, maps, state, follower_pose=torch.cat((near, state[:, 3:]), -1))
    rigid_cane = cane_contacts(env.pair, grids, maps, state)["obstacle"]
    short_cane = cane_contacts(env.pair, grids, maps, state, follower_xy=near)["obstacle"]
    clear = ~walked["robot"] & ~walked["follower"]
    return state, near, clear & rigid_cane & ~short_cane, clear & short_cane


def test_env_checks_the_cane_to_where_the_person_is():
    """With the cane checked (``collide_cane``), a person on a leash who walked up is clear
    where the rigid cane to 1.5 m would touch a wall, and touches one their own cane touches."""
    env = gdrl.GuideDogEnv(
        batch_size=[1], pool_size=1, seed=0, collide_cane=True, follower={"model": "leash"}
    )
    env.reset()
    state, near, missed, touched = _cane_cases(env)
    assert missed.any() and touched.any()
    for chosen, expected in ((missed, False), (touched, True)):
        i = int(chosen.nonzero()[0, 0])
        env._state = state[i : i + 1]
        env.follower.position = near[i : i + 1]
        assert env._contacts()["follower"].item() == expected


def test_evaluation_measures_the_cane_to_where_the_person_is():
    """The safety rule's cane check in the evaluation reads the person's pose, not the rigid
    cane's: the same poses count as a cane collision for a rigid follower only."""
    from tensordict import TensorDict

    from gdrl.evaluation.episodes import _cane_collisions

    flags = {}
    for model in ("rigid", "leash"):
        env = gdrl.GuideDogEnv(batch_size=[1], pool_size=1, seed=0, follower={"model": model})
        state, near, missed, _ = _cane_cases(env)
        i = int(missed.nonzero()[0, 0])
        pose = torch.cat((near[i], state[i, 3:]))
        if model == "rigid":
            pose = env.pair.follower_pose(state[i : i + 1])[0]
        nxt = TensorDict(
            {"robot_pose": state[i, :3].view(1, 1, 3), "follower_pose": pose.view(1, 1, 3)}, [1, 1]
        )
        within = torch.ones(1, 1, dtype=torch.bool)
        flags[model] = _cane_collisions(env, nxt, within, torch.zeros(1, dtype=torch.long)).item()
    assert flags == {"rigid": True, "leash": False}


def test_reward_terms_read_the_hitch_angle_to_the_person():
    """A custom reward term sees the same hitch angle as the observation and the jackknife."""
    from gdrl.envs.rewards import RewardConfig

    reward = RewardConfig(custom_terms={"hitch": lambda ctx: ctx.hitch_angle})
    env = gdrl.GuideDogEnv(batch_size=[8], pool_size=8, reward=reward, follower={"model": "walker"})
    td = env.rollout(6, break_when_any_done=False)["next"]
    assert torch.allclose(td["reward_terms", "hitch"], td["hitch_angle"], atol=1e-6)
