"""The classical baselines on maps with known answers: a straight corridor, an L corridor the
pair can turn, and one too tight for the trailer."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import gdrl
from gdrl.baselines import LatticePlanner, LatticePolicy, LookaheadPolicy, PursuitPolicy
from gdrl.baselines.model import model_state
from gdrl.evaluation import run_episodes
from tests.conftest import write_ros_map


def straight_corridor(tmp_path, worlds=2, **kwargs):
    corridor = np.zeros((24, 130), dtype=bool)  # 2.4 m x 13 m at 0.1 m, walled
    corridor[[0, -1], :] = True
    corridor[:, [0, -1]] = True
    path = write_ros_map(tmp_path, corridor, resolution=0.1)
    return gdrl.GuideDogEnv(
        batch_size=[worlds],
        scenario="map",
        map_file=path,
        start=[2.5, 1.2, 0.0],
        goal=[11.5, 1.2],
        lidar={"compile": False},
        **kwargs,
    )


def l_corridor(tmp_path, width: float):
    """A corridor of ``width`` metres along y = 1 .. 1 + width to x = 8, then up to y = 9.5;
    the pair starts heading along it, the goal is near the top of the second leg."""
    n, res = 100, 0.1
    ys, xs = np.mgrid[0:n, 0:n]
    cx, cy = (xs + 0.5) * res, (ys + 0.5) * res
    free = (cy >= 1) & (cy <= 1 + width) & (cx >= 0.5) & (cx <= 8)
    free |= (cx >= 8 - width) & (cx <= 8) & (cy >= 1) & (cy <= 9.5)
    path = write_ros_map(tmp_path, (~free)[::-1], resolution=res)  # image rows top first
    return gdrl.GuideDogEnv(
        batch_size=[1],
        scenario="map",
        map_file=path,
        start=[3.0, 1 + width / 2, 0.0],
        goal=[8 - width / 2, 8.5],
        lidar={"compile": False},
    )


@pytest.mark.parametrize("policy", ["lookahead", "lattice"])
def test_a_straight_corridor_is_driven_straight_to_its_goal(tmp_path, policy):
    env = straight_corridor(tmp_path)
    driver = LookaheadPolicy(env) if policy == "lookahead" else LatticePolicy(env)
    for r in run_episodes(env, driver, max_steps=120):
        assert r.success and not r.robot_collision and not r.follower_collision, r.outcome
        assert abs(r.robot_xy[:, 1] - 1.2).max() < 0.3  # straight down the middle
        if policy == "lattice":  # 8.5 m to the goal's radius at 0.18 m/step, and the speed-up
            assert r.steps <= 49, r.steps
    if policy == "lattice":  # the env did what the plans said: no re-plan
        assert driver.stats()["plans"] == 2 and driver.stats()["plan_found_rate"] == 1.0


def test_on_an_l_corridor_the_lattice_keeps_the_follower_clear_where_pursuit_does_not(tmp_path):
    """1.6 m wide: the pursuit steers at the local targets and its follower cuts the corner into
    the wall; the lattice's plan swings the robot wide and keeps the follower clear."""
    env = l_corridor(tmp_path, 1.6)
    pursuit = run_episodes(env, PursuitPolicy.for_env(env), max_steps=200)[0]
    assert pursuit.follower_collision
    assert LatticePlanner(env).plan_episodes().found.all()
    lattice = LatticePolicy(env)
    result = run_episodes(env, lattice, max_steps=200)[0]
    assert result.success and not result.follower_collision and not result.jackknife
    assert result.min_follower_clearance_m > 0


def test_a_turn_too_tight_for_the_trailer_has_no_plan(tmp_path):
    """1.0 m wide: the robot fits round the corner, the follower on its 1.5 m cane does not.
    The search runs out of states (exhausted), not out of budget, and returns no plan."""
    env = l_corridor(tmp_path, 1.0)
    td = env.reset()
    plan = LatticePlanner(env).plan(model_state(td, env), td["episode_index"][:, 0])
    assert not plan.found.any() and plan.exhausted.all()
    assert (plan.actions < 0).all() and plan.length.sum() == 0
    assert LatticePlanner(env).plan_episodes().exhausted.all()  # the oracle of the pool
    policy = LatticePolicy(env)
    run_episodes(env, policy, max_steps=5)
    assert policy.stats()["plan_found_rate"] == 0.0
    assert policy.stats()["plan_exhausted_rate"] == 1.0


def test_a_search_out_of_budget_is_tried_again_with_the_retry_settings(tmp_path):
    """On the 1.6 m L corridor 50 expansions are too few; the retry's default budget plans it,
    and the merged plan drives the pair round the corner unhurt."""
    env = l_corridor(tmp_path, 1.6)
    alone = LatticePolicy(env, max_expansions=50)
    run_episodes(env, alone, max_steps=5)
    assert alone.stats()["plan_found_rate"] == 0.0 and alone.stats()["plan_exhausted_rate"] == 0.0
    retried = LatticePolicy(env, max_expansions=50, retry={"max_expansions": 20000})
    result = run_episodes(env, retried, max_steps=200)[0]
    assert retried.stats()["plan_found_rate"] == 1.0
    assert result.success and not result.follower_collision and not result.jackknife


def test_the_lattice_replans_when_the_pair_leaves_its_plan(tmp_path):
    env = straight_corridor(tmp_path, worlds=1)
    policy = LatticePolicy(env)
    td = policy(env.reset())
    td = env.step(td)["next"]
    policy(td.clone())
    assert policy.stats()["plans"] == 1  # on its plan
    pushed = td.clone()
    pushed["robot_pose"][:, 1] += 0.2
    policy(pushed)
    assert policy.stats()["plans"] == 2


def test_lattice_settings_are_checked(tmp_path):
    env = straight_corridor(tmp_path, worlds=1)
    with pytest.raises(ValueError, match="heuristic_weight"):
        LatticePlanner(env, heuristic_weight=0.5)
    with pytest.raises(ValueError, match="pops"):
        LatticePlanner(env, pops=0)
    with pytest.raises(ValueError, match="replan_tolerance"):
        LatticePolicy(env, replan_tolerance=0.0)


def test_the_model_steps_as_the_env_steps(tmp_path):
    """model_step from each env output reproduces the env's next state, target index and
    contacts, step by step, as one pair turns into the corridor's wall (the robot touches it,
    the follower is folded past the jackknife limit) and the other drives straight on. The model
    counts the cane with the follower, as an env with ``collide_cane`` does."""
    from gdrl.baselines.model import model_step

    env = straight_corridor(tmp_path, collide_cane=True)
    env.reward_config.terminate_on_jackknife = False
    td = env.reset()
    touched, folded = torch.zeros(2, dtype=torch.bool), torch.zeros(2, dtype=torch.bool)
    for k in range(12):
        action = torch.tensor([3 if k < 2 else 0, 3])  # up to speed, then LEFT; FASTER
        nxt, contact, _ = model_step(env, model_state(td, env), action, td["episode_index"][:, 0])
        td["action"] = action
        out = env.step(td)["next"]
        assert torch.equal(nxt["state"], model_state(out, env)["state"]), k
        assert torch.equal(nxt["target"], out["target_index"][:, 0]), k
        for name in ("robot", "follower", "jackknife"):
            assert torch.equal(contact[name], out["collision", name][:, 0]), (k, name)
        touched, folded = touched | contact["robot"], folded | contact["jackknife"]
        if out["done"].any():
            break
        td = out
    assert touched.tolist() == [True, False] and out["collision", "robot"][0, 0]
    assert folded.tolist() == [True, False]


def test_the_model_counts_what_only_the_cane_touches(tmp_path):
    """A pole that only the cane meets on a left arc: the model's follower contact, which holds
    the cane's, finds it where the env's own check (without ``collide_cane``) finds nothing, and
    :func:`unsafe`, what the planners reject, holds there."""
    from gdrl.baselines.model import model_step, unsafe
    from tests.test_safety import arc_env, cane_only_cell, room

    (tmp_path / "empty").mkdir()
    row, col = cane_only_cell(arc_env(room(tmp_path / "empty")))
    env = arc_env(room(tmp_path, pillar=((99 - row, 100 - row), (col, col + 1))))
    td = env.reset()
    current, episode = model_state(td, env), td["episode_index"][:, 0]
    cane, bodies, rejected = [], [], []
    for _ in range(60):
        current, contact, _ = model_step(env, current, torch.zeros(1, dtype=torch.long), episode)
        own = env.contacts(current["state"], env.pool.map_index[episode])
        cane.append(bool(contact["follower"][0]))
        bodies.append(bool(own["robot"][0] | own["follower"][0]))
        rejected.append(bool(unsafe(contact)[0]))
    assert any(cane) and not any(bodies) and rejected == cane


def corridor_with_a_person(tmp_path, actions="meta", worlds=1):
    """The straight corridor with one person standing on its centre line at x = 6 m, 3.5 m ahead
    of the pair (they barely move: a preferred speed of 0.01 m/s), in each of ``worlds``."""
    corridor = np.zeros((24, 130), dtype=bool)
    corridor[[0, -1], :] = True
    corridor[:, [0, -1]] = True
    tmp_path.mkdir(parents=True, exist_ok=True)
    path = write_ros_map(tmp_path, corridor, resolution=0.1)
    stop = {"target_speeds": [0.0, 0.12, 0.24, 0.36], "initial_speed_level": 1}
    env = gdrl.GuideDogEnv(
        batch_size=[worlds], scenario="map", map_file=path, start=[2.5, 1.2, 0.0], goal=[11.5, 1.2],
        lidar={"compile": False}, pedestrians={"count": 1, "speed": [0.01, 0.01]},
        actions={**stop, "turn_at_rest": False} if actions == "stop" else {},
    )  # fmt: skip
    env.reset()

    def place(td):
        env.crowd.position[:] = torch.tensor([6.0, 1.2])
        env.crowd.goal = env.crowd.position.clone()
        env.crowd.velocity.zero_()
        return td

    return env, place


class PersonStandsThere:
    """``policy``, with the person placed where ``place`` puts them before the first decision."""

    def __init__(self, policy, env, place) -> None:
        self.policy, self.env, self.place, self.placed = policy, env, place, False

    def __call__(self, td):
        if not self.placed:
            self.place(td)
            td["pedestrian_pose"][..., :2] = self.env.crowd.position
            td["pedestrian_velocity"].zero_()
            self.placed = True
        return self.policy(td)


@pytest.mark.parametrize("actions", ["meta", "stop"])
def test_the_crowd_lookahead_keeps_clear_of_a_person_the_blind_one_hits(tmp_path, actions):
    """The same corridor, the same standing person: the lookahead that sees people keeps clear of
    them (passing or stopping), the blind one drives into them."""
    from gdrl.baselines import CrowdLookaheadPolicy

    results = {}
    for name, cls in (("blind", LookaheadPolicy), ("aware", CrowdLookaheadPolicy)):
        env, place = corridor_with_a_person(tmp_path / name, actions)
        act = PersonStandsThere(cls.for_env(env), env, place)
        (result,) = run_episodes(env, act, max_steps=40)
        results[name] = result.min_pedestrian_distance_m
    assert results["blind"] < 0  # drives into the person
    assert results["aware"] > 0.1


def test_the_crowd_lookahead_does_not_see_through_walls(tmp_path):
    """A person 3 m ahead in the open is seen; behind a wall across the corridor, not."""
    from gdrl.baselines import CrowdLookaheadPolicy

    env, _ = corridor_with_a_person(tmp_path)
    policy = CrowdLookaheadPolicy.for_env(env)
    td = env.reset()
    ahead = td["robot_pose"][:, :2] + torch.tensor([3.0, 0.0])
    td["pedestrian_pose"][..., :2] = ahead
    env.crowd.radius[:] = 0.25
    td["lidar_ranges"][:] = 2.75  # the beam ahead stops at the person's rim
    centres, _, radii = policy._visible(td)
    assert torch.equal(centres[0, 0], ahead[0]) and radii[0, 0] == 0.25
    td["lidar_ranges"][:] = 1.5  # a wall 1.5 m ahead, in front of the person
    centres, _, radii = policy._visible(td)
    assert centres[0, 0, 0] > 1e5 and radii[0, 0] == 0
    # a person 2 m ahead of a standing pair, walking at it at 1 m/s: 0.4 m from the robot's front
    # at 1 s (clear of the 0.3 m margin), touching it at 1.5 s, their centre inside it at 2 s
    policy._seen = (
        torch.tensor([[[2.0, 0.0]]]),
        torch.tensor([[[-1.0, 0.0]]]),
        torch.tensor([[0.25]]),
    )
    standing = torch.zeros(1, 4)
    costs = [float(policy.step_cost(step, standing, td, 1)) for step in range(4)]
    assert costs[:2] == [0.0, 0.0] and 0 < costs[2] < costs[3]
    with pytest.raises(ValueError, match="margin"):
        CrowdLookaheadPolicy(env, margin=-1.0)
    static, _ = corridor_with_a_person(tmp_path / "static")
    static.crowd = None
    with pytest.raises(ValueError, match="needs people"):
        CrowdLookaheadPolicy(static)
