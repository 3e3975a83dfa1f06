"""The velocity-obstacle policy for the pair (gdrl.baselines.VelocityObstaclePolicy): the pair
answers for its own motion only, counts the follower's swing, yields by braking in line, and
keeps clear of a person in a corridor that the blind lookahead drives into."""

from __future__ import annotations

import pytest
import torch

from gdrl.baselines import LookaheadPolicy, VelocityObstaclePolicy
from gdrl.evaluation import run_episodes
from tests.test_baselines import PersonStandsThere, corridor_with_a_person


def _policy(tmp_path, still, seen, waited=0.0):
    """The policy on the corridor (a standstill level), ready to price rollouts from the pair
    states ``still`` ``(1, 4)`` against the people ``seen`` (centres, velocities, radii)."""
    env, _ = corridor_with_a_person(tmp_path, "stop")
    policy = VelocityObstaclePolicy.for_env(env)
    policy._still, policy._seen = still, seen
    policy._waited, policy._intrusion = torch.tensor([waited]), None
    return env, policy, env.reset()


def _seen(x, y, vx, vy, radius=0.25):
    return torch.tensor([[[x, y]]]), torch.tensor([[[vx, vy]]]), torch.tensor([[radius]])


def _intrusion(policy, step, state, td):
    policy._intrusion = None
    assert policy.step_cost(step, state, td, 1) == 0.0  # nothing added to the static cost
    return float(policy._intrusion[0])


def test_standing_still_is_never_in_the_obstacle_and_closing_in_is(tmp_path):
    """A person 2 m ahead of the robot's centre (its front at 0.35 m), walking at it at 1 m/s:
    standing still never intrudes, though they touch at 1.5 s (theirs to avoid). At 1 s they
    are 0.4 m from a standing robot's front; a rollout 0.2 m on is 0.2 m from them, 0.1 m
    deeper into the 0.3 m margin than standing would be. Walking away: no intrusion. After
    ``patience`` seconds of waiting the margin is 0.05 m: 0.2 m is clear of it."""
    still = torch.zeros(1, 4)
    _, policy, td = _policy(tmp_path, still, _seen(2.0, 0.0, -1.0, 0.0))
    assert [_intrusion(policy, s, still, td) for s in range(6)] == [0.0] * 6
    on = torch.tensor([[0.2, 0.0, 0.0, 0.0]])
    assert _intrusion(policy, 1, on, td) == pytest.approx(0.1, abs=1e-5)
    policy._waited = torch.tensor([5.0])
    assert _intrusion(policy, 1, on, td) == 0.0
    policy._waited = torch.tensor([0.0])
    policy._seen = _seen(2.0, 0.0, 1.0, 0.0)
    assert _intrusion(policy, 1, on, td) == 0.0


def test_the_follower_swinging_towards_a_person_is_in_the_obstacle(tmp_path):
    """The robot turned 90 degrees left on the spot at the origin, the cane still along -x: a
    person standing 0.1 m beyond where a swung cane would put the follower is far from the
    robot, and reached by the follower only: the rollout that swings it (the 4th state, the
    cane's heading, turned towards them) is in the obstacle."""
    still = torch.tensor([[0.0, 0.0, torch.pi / 2, 0.0]])
    env, policy, td = _policy(tmp_path, still, None)
    follower = env.pair.follower_pose(still)[0, :2]
    swung = torch.tensor([[0.0, 0.0, torch.pi / 2, -0.6]])
    towards = env.pair.follower_pose(swung)[0, :2]
    reach = env.robot.follower_radius + 0.25 + 0.1
    person = towards + (towards - follower) / (towards - follower).norm() * reach
    assert person.norm() - 0.5 > 0.3  # the robot's corners are within 0.5 m of its centre
    policy._seen = _seen(float(person[0]), float(person[1]), 0.0, 0.0)
    assert _intrusion(policy, 0, swung, td) > 0.0


def test_the_pair_yields_by_braking_in_line_where_the_plan_closes_in():
    """The lookahead's choice on the static map (the cheapest sequence) is taken where it is
    clear; where it intrudes, SLOWER held; a cheaper sequence that would turn away is not."""
    policy = VelocityObstaclePolicy.__new__(VelocityObstaclePolicy)
    policy.sequences = torch.tensor([[0, 0], [1, 1], [4, 4]])  # LEFT, IDLE, SLOWER held
    policy._brake = 2
    cost = torch.tensor([[1.0, 2.0, 3.0], [1.0, 2.0, 3.0]])
    policy._intrusion = torch.tensor([0.0, 0.0, 0.0, 0.2, 0.0, 0.0])
    chosen = policy.choose(cost).argmin(dim=-1)
    assert chosen.tolist() == [0, 2] and policy.yielded.tolist() == [False, True]


def test_the_velocity_obstacle_keeps_clear_of_a_person_the_blind_lookahead_hits(tmp_path):
    results = {}
    for name, cls in (("blind", LookaheadPolicy), ("aware", VelocityObstaclePolicy)):
        env, place = corridor_with_a_person(tmp_path / name, "stop")
        act = PersonStandsThere(cls.for_env(env), env, place)
        (result,) = run_episodes(env, act, max_steps=40)
        results[name] = result.min_pedestrian_distance_m
    assert results["blind"] < 0
    assert results["aware"] > 0.1


def test_the_velocity_obstacle_needs_people_and_a_standstill(tmp_path):
    env, _ = corridor_with_a_person(tmp_path / "meta")
    with pytest.raises(ValueError, match="env/actions=stop"):
        VelocityObstaclePolicy(env)
    static, _ = corridor_with_a_person(tmp_path / "static", "stop")
    static.crowd = None
    with pytest.raises(ValueError, match="policy=velocity_obstacle needs people"):
        VelocityObstaclePolicy(static)
    with pytest.raises(ValueError, match="policy.patience"):
        VelocityObstaclePolicy(corridor_with_a_person(tmp_path / "p", "stop")[0], patience=-1)
