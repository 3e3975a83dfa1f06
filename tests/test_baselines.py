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


def straight_corridor(tmp_path, worlds=2):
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
    """model_step from an env output reproduces the env's next state and target index."""
    from gdrl.baselines.model import model_step

    env = straight_corridor(tmp_path)
    td = env.reset()
    action = torch.tensor([0, 3])
    nxt, contact, _ = model_step(env, model_state(td, env), action, td["episode_index"][:, 0])
    td["action"] = action
    out = env.step(td)["next"]
    assert torch.equal(nxt["state"], model_state(out, env)["state"])
    assert torch.equal(nxt["target"], out["target_index"][:, 0])
    assert not contact["robot"].any()
