"""The velocity-obstacle policy for the pair (gdrl.baselines.VelocityObstaclePolicy): the pair
answers for its own motion only, counts the follower, brakes for a person in a corridor that the
blind lookahead drives into, and goes on once the way is clear."""

from __future__ import annotations

import pytest
import torch

from gdrl.baselines import LookaheadPolicy, VelocityObstaclePolicy
from gdrl.evaluation import run_episodes
from gdrl.safety.people import nearest_gaps
from tests.test_baselines import PersonStandsThere, corridor_with_a_person


def test_the_nearest_body_is_the_follower_where_the_person_stands_by_it(tmp_path):
    """The pair straight along +x from the origin: a person 0.2 m beyond the follower's rim,
    behind it, is 0.2 m from the pair (its follower), and more than 1.5 m from the robot."""
    env, _ = corridor_with_a_person(tmp_path, "stop")
    state = torch.zeros(1, 4)
    follower = env.pair.follower_pose(state)[0, :2]
    person = follower - torch.tensor([env.robot.follower_radius + 0.25 + 0.2, 0.0])
    gap = nearest_gaps(env.pair, state, person.view(1, 1, 2), torch.tensor([[0.25]]))
    assert float(gap) == pytest.approx(0.2, abs=1e-5)
    assert float(person.norm()) > 1.5


def _looking_at(tmp_path, at, velocity):
    """The policy and the corridor's first observation, the one person at ``at`` walking at
    ``velocity``, in plain sight."""
    env, _ = corridor_with_a_person(tmp_path, "stop")
    policy = VelocityObstaclePolicy.for_env(env)
    td = env.reset()
    policy._waited = torch.zeros(1)
    td["pedestrian_pose"][..., :2] = torch.tensor(at)
    td["pedestrian_velocity"][:] = torch.tensor(velocity)
    td["lidar_ranges"][:] = env.lidar.max_range
    env.crowd.radius[:] = 0.25
    return env, policy, td


def test_standing_still_never_intrudes_and_driving_at_a_person_does(tmp_path):
    """The pair at rest facing +x, a person 1.5 m ahead of its centre walking at it at 1 m/s:
    SLOWER held (standing) never intrudes, theirs to avoid; FASTER held does; walking away at
    1 m/s, they leave room for it. A person standing where FASTER held for 3 s ends 0.15 m
    from them: 0.15 m into the 0.3 m margin, and clear of the 0.05 m one after ``patience``."""
    env, policy, td = _looking_at(tmp_path, [4.0, 1.2], [-1.0, 0.0])
    names = env.action_set.names
    stand = torch.full((1, 6), names.index("SLOWER"))
    go = torch.full((1, 6), names.index("FASTER"))
    assert float(policy._intrusion(td, stand)) == 0.0
    assert float(policy._intrusion(td, go)) > 0.0
    env, policy, td = _looking_at(tmp_path / "away", [4.0, 1.2], [1.0, 0.0])
    assert float(policy._intrusion(td, go)) == 0.0
    from gdrl.baselines.model import model_state, model_step

    current, episode = model_state(td, env), td["episode_index"][:, 0]
    for step in range(6):  # where FASTER held takes the pair
        current, _, _ = model_step(env, current, go[:, step], episode, margins=False)
    front = float(current["state"][0, 0]) + env.robot.length / 2
    env, policy, td = _looking_at(tmp_path / "there", [front + 0.25 + 0.15, 1.2], [0.0, 0.0])
    assert float(policy._intrusion(td, go)) == pytest.approx(0.15, abs=1e-3)
    policy._waited = torch.tensor([policy.patience])
    assert float(policy._intrusion(td, go)) == 0.0


def test_the_velocity_obstacle_keeps_clear_of_a_person_the_blind_lookahead_hits(tmp_path):
    results = {}
    for name, cls in (("blind", LookaheadPolicy), ("aware", VelocityObstaclePolicy)):
        env, place = corridor_with_a_person(tmp_path / name, "stop")
        act = PersonStandsThere(cls.for_env(env), env, place)
        (result,) = run_episodes(env, act, max_steps=40)
        results[name] = result.min_pedestrian_distance_m
    assert results["blind"] < 0
    assert results["aware"] > 0.1


class LeavesAfter(PersonStandsThere):
    """The standing person, who walks off the map's corridor (put far away) after ``steps``."""

    def __init__(self, policy, env, place, steps) -> None:
        super().__init__(policy, env, place)
        self.steps, self.calls = steps, 0

    def __call__(self, td):
        self.calls += 1
        if self.calls == self.steps:
            self.env.crowd.position[:] = torch.tensor([12.5, 2.0])
            self.env.crowd.goal = self.env.crowd.position.clone()
            td["pedestrian_pose"][..., :2] = self.env.crowd.position
        return super().__call__(td)


def test_the_pair_waits_for_a_person_in_its_way_and_goes_on_when_they_leave(tmp_path):
    """The person stands on the route for 20 s: the pair brakes short of them and waits; they
    leave: it reaches the goal, 9 m from its start, without touching anyone."""
    env, place = corridor_with_a_person(tmp_path, "stop")
    policy = VelocityObstaclePolicy.for_env(env)
    (result,) = run_episodes(env, LeavesAfter(policy, env, place, 40), max_steps=150)
    assert result.outcome == "goal"
    assert result.min_pedestrian_distance_m > 0.1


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
