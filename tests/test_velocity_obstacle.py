"""The velocity-obstacle policy for the pair (gdrl.baselines.VelocityObstaclePolicy): the pair
answers for its own motion only, counts the follower's swing, and keeps clear of a person in
a corridor that the blind lookahead drives into."""

from __future__ import annotations

import pytest
import torch

from gdrl.baselines import LookaheadPolicy, VelocityObstaclePolicy
from gdrl.evaluation import run_episodes
from tests.test_baselines import PersonStandsThere, corridor_with_a_person


def _seen(x, y, vx, vy, radius=0.25):
    return torch.tensor([[[x, y]]]), torch.tensor([[[vx, vy]]]), torch.tensor([[radius]])


def test_standing_still_is_never_in_the_obstacle_and_closing_in_is(tmp_path):
    """A person 2 m ahead of the robot's centre (its front at 0.35 m), walking at it at 1 m/s:
    standing still costs nothing at any step, though they touch at 1.5 s (theirs to avoid).
    At 1 s they are 0.4 m from a standing robot's front; a rollout 0.2 m on is 0.2 m from
    them, 0.1 m deeper into the 0.3 m margin than standing would be: 1e3 + 1e2 x 0.1. The same
    person walking away: no cost."""
    env, _ = corridor_with_a_person(tmp_path)
    policy = VelocityObstaclePolicy.for_env(env)
    td = env.reset()
    still = torch.zeros(1, 4)
    policy._still = still
    policy._seen = _seen(2.0, 0.0, -1.0, 0.0)
    assert [float(policy.step_cost(s, still, td, 1)) for s in range(6)] == [0.0] * 6
    on = torch.tensor([[0.2, 0.0, 0.0, 0.0]])
    assert float(policy.step_cost(1, on, td, 1)) == pytest.approx(1e3 + 1e2 * 0.1, abs=1e-3)
    policy._seen = _seen(2.0, 0.0, 1.0, 0.0)
    assert float(policy.step_cost(1, on, td, 1)) == 0.0


def test_the_follower_swinging_towards_a_person_is_in_the_obstacle(tmp_path):
    """The robot turned 90 degrees left on the spot at the origin, the cane still pointing back
    along -x: the follower (1.5 m of cane behind the hitch) stays where it was, and a person
    standing 0.3 m from where the cane would swing it is reached by the follower, not the
    robot: the rollout that swings the cane round (the 4th state, the cane's heading, turned
    towards the person) is in the obstacle; the one that keeps it is not."""
    env, _ = corridor_with_a_person(tmp_path)
    policy = VelocityObstaclePolicy.for_env(env)
    td = env.reset()
    still = torch.tensor([[0.0, 0.0, torch.pi / 2, 0.0]])
    follower = env.pair.follower_pose(still)[0, :2]
    swung = torch.tensor([[0.0, 0.0, torch.pi / 2, -0.6]])
    towards = env.pair.follower_pose(swung)[0, :2]
    person = towards + (towards - follower) / (towards - follower).norm() * (
        env.robot.follower_radius + 0.25 + 0.1
    )
    robot_gap = person.norm() - 0.5  # the robot's corners are within 0.5 m of its centre
    assert robot_gap > 0.3  # the robot itself keeps the margin
    policy._still = still
    policy._seen = _seen(float(person[0]), float(person[1]), 0.0, 0.0)
    assert float(policy.step_cost(0, swung, td, 1)) > 1e3
    assert float(policy.step_cost(0, still, td, 1)) == 0.0


@pytest.mark.parametrize("actions", ["meta", "stop"])
def test_the_velocity_obstacle_keeps_clear_of_a_person_the_blind_lookahead_hits(tmp_path, actions):
    results = {}
    for name, cls in (("blind", LookaheadPolicy), ("aware", VelocityObstaclePolicy)):
        env, place = corridor_with_a_person(tmp_path / name, actions)
        act = PersonStandsThere(cls.for_env(env), env, place)
        (result,) = run_episodes(env, act, max_steps=40)
        results[name] = result.min_pedestrian_distance_m
    assert results["blind"] < 0
    assert results["aware"] > 0.1


def test_the_velocity_obstacle_needs_people(tmp_path):
    static, _ = corridor_with_a_person(tmp_path)
    static.crowd = None
    with pytest.raises(ValueError, match="policy=velocity_obstacle needs people"):
        VelocityObstaclePolicy(static)
