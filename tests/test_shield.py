"""The shield (gdrl.shield) on scenes with known answers: a pair held in a turn too tight for
its trailer jackknifes unshielded and never with the pair shield; a pair turned into a wall hits
it unshielded and never with the map shield; a pair in the open is never overridden."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest
import torch
from torchrl.modules import QValueActor

import gdrl
from gdrl.evaluation import run_episodes
from gdrl.shield import Shield
from tests.conftest import open_grid, write_ros_map

LEFT, IDLE, RIGHT, FASTER, SLOWER = range(5)  # highway-env's DiscreteMetaAction order


class Preference(torch.nn.Module):
    """Q-values that rank the actions in a fixed order, whatever the observation."""

    def __init__(self, *order: int, n: int = 5) -> None:
        super().__init__()
        values = torch.zeros(n)
        values[list(order)] = torch.linspace(1.0, 0.5, len(order))
        self.register_buffer("values", values)

    def forward(self, observation):
        return self.values.expand(*observation.shape[:-1], -1).clone()


def room(tmp_path, *, start, worlds=1, **kwargs):
    """A walled 10 x 10 m room; the goal sits in a corner the pair is not driven to."""
    path = write_ros_map(tmp_path, open_grid(100, 100), resolution=0.1)
    return gdrl.GuideDogEnv(
        batch_size=[worlds],
        scenario="map",
        map_file=path,
        start=start,
        goal=[1.0, 9.0],
        lidar={"compile": False},
        **kwargs,
    )


def actor(env, *order):
    return QValueActor(Preference(*order), in_keys=["observation"], spec=env.action_spec_unbatched)


def test_the_pair_shield_keeps_a_pair_held_in_a_tight_turn_from_jackknifing(tmp_path):
    """LEFT held at the slowest speed circles the robot on a 0.2 m radius, far inside the 1.5 m
    cane: the hitch angle runs past its limit. The shield lets the agent turn, never that far."""
    env = room(tmp_path, start=[5.0, 5.0, 0.0])
    turner = actor(env, LEFT, SLOWER)
    (raw,) = run_episodes(env, turner, max_steps=60)
    assert raw.jackknife, raw.outcome
    shield = Shield(turner, env, knows="pair", horizon=6)
    (shielded,) = run_episodes(env, shield, max_steps=60)
    assert not shielded.jackknife and not shielded.robot_collision and shielded.timeout
    assert shielded.max_abs_hitch_angle_rad <= env.robot.max_hitch_angle
    assert shielded.max_abs_hitch_angle_rad > 0.8  # it turned hard: only the jackknife is masked
    assert shielded.shield_interventions > 0


def test_the_map_shield_keeps_a_pair_turned_at_a_wall_off_it(tmp_path):
    """Along the room's bottom wall, 1.2 m from it, a policy that turns towards it: RIGHT held
    jackknifes the pair; kept from jackknifing (the pair shield, which does not know the wall),
    the robot hits the wall. The map shield lets it drive on along the wall."""
    env = room(tmp_path, start=[3.0, 1.2, 0.0])
    driver = actor(env, RIGHT, FASTER, IDLE)
    (raw,) = run_episodes(env, driver, max_steps=15)
    assert raw.jackknife, raw.outcome  # at the start's slow speed, RIGHT held jackknifes first
    (pair,) = run_episodes(env, Shield(driver, env, knows="pair"), max_steps=15)
    assert pair.robot_collision and not pair.jackknife, pair.outcome
    shield = Shield(driver, env, knows="map", horizon=12, primitives=2)
    (shielded,) = run_episodes(env, shield, max_steps=15)
    assert not (shielded.robot_collision or shielded.follower_collision or shielded.cane_collision)
    assert not shielded.jackknife and shielded.timeout and shielded.shield_interventions > 0
    # it drove on: further along the wall than a circle of RIGHT held (0.6 m radius) reaches
    assert shielded.robot_xy[-1, 0] > 3.0 + 2 * 0.6


def test_in_the_open_the_shield_masks_nothing(tmp_path):
    env = room(tmp_path, start=[5.0, 5.0, 0.0], worlds=3)
    td = env.reset()
    for knows in ("pair", "map"):
        shield = Shield(actor(env, IDLE), env, knows=knows)
        assert shield.safe_actions(td).all()
        out = shield(td.clone())
        assert (out["action"] == IDLE).all() and not out["shielded"].any()


def test_with_no_safe_action_the_shield_keeps_to_the_plan_it_found(tmp_path):
    """When a search finds no safe action, the shield follows the continuation that made its
    last action safe, for as long as that plan lasts and the world is where the plan put it."""
    env = room(tmp_path, start=[5.0, 5.0, 0.0])

    def nothing_safe(current, episode, people=None):  # and the last continuation as the plan
        none, last = torch.zeros(1, 5, dtype=torch.bool), torch.full((1, 5), 4, dtype=torch.long)
        return none, last, torch.zeros(1, 5, dtype=torch.long)

    shield = Shield(actor(env, IDLE), env, knows="pair", horizon=4)
    td = shield(env.reset())
    plan = shield._plan["actions"][0].tolist()  # the continuation that made IDLE safe
    assert len(plan) == 3 and plan != [SLOWER] * 3  # not what nothing_safe offers
    shield._search = nothing_safe
    for expected in plan:
        td = shield(env.step(td)["next"])
        assert td["action"].item() == expected
        assert td["shielded"].item() == (expected != IDLE)
    td = shield(env.step(td)["next"])  # the plan has run out: the policy's own action
    assert td["action"].item() == IDLE and not td["shielded"].item()

    shield = Shield(actor(env, IDLE), env, knows="pair", horizon=4)
    td = env.step(shield(env.reset()))["next"]
    td["robot_pose"][:, 0] += 0.05  # the world is not where the plan put it
    shield._search = nothing_safe
    assert shield(td)["action"].item() == IDLE


def test_a_plan_holds_where_the_heading_wraps_round(tmp_path):
    """A world a hair either side of heading +-pi is where its plan put it."""
    from gdrl.baselines.model import model_state

    env = room(tmp_path, start=[5.0, 5.0, 0.0])
    shield = Shield(actor(env, IDLE), env, knows="pair", horizon=4)
    now = model_state(shield(env.reset()), env)
    for key in ("state", "speed", "turn_rate"):
        shield._plan[key] = now[key].clone()
    now["state"][:, 2] = math.pi - 1e-6
    shield._plan["state"][:, 2] = -math.pi + 1e-6
    assert shield._backup(now).item() == shield._plan["actions"][0, 0].item()
    shield._plan["state"][:, 2] = 0.0  # half a turn off: not there
    assert shield._backup(now).item() == -1


def test_shield_settings_are_checked(tmp_path):
    env = room(tmp_path, start=[5.0, 5.0, 0.0])
    with pytest.raises(ValueError, match="shield.knows"):
        Shield(actor(env, IDLE), env, knows="oracle")
    with pytest.raises(ValueError, match="shield.horizon must be >= 1 \\+ primitives = 2"):
        Shield(actor(env, IDLE), env, horizon=0)
    with pytest.raises(ValueError, match="shield.primitives must be >= 1, got 0"):
        Shield(actor(env, IDLE), env, horizon=6, primitives=0)
    with pytest.raises(ValueError, match="= 3 steps, got 2"):
        Shield(actor(env, IDLE), env, horizon=2, primitives=2)
    with pytest.raises(TypeError, match="Q-value policy"):
        Shield(lambda td: td, env)
    leash = room(tmp_path, start=[5.0, 5.0, 0.0], follower={"model": "leash"})
    with pytest.raises(ValueError, match="the rigid cane without faults"):
        Shield(actor(leash, IDLE), leash)
    slip = room(tmp_path, start=[5.0, 5.0, 0.0], perturbations={"speed_gain": [0.8, 1.0]})
    with pytest.raises(ValueError, match="the rigid cane without faults"):
        Shield(actor(slip, IDLE), slip)


def test_a_shield_for_a_baseline_is_refused_in_one_line(tmp_path):
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "gdrl.evaluate",
            "policy=pursuit",
            "shield=pair",
            f"hydra.run.dir={tmp_path}",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode != 0
    assert "shield=NAME filters a trained agent's actions" in result.stderr
    assert "Traceback" not in result.stderr


def test_interventions_are_counted_within_each_episode_only():
    """A policy that reports every step as shielded: each episode counts exactly its own steps,
    none of those the rollout runs on after it ended (the worlds end at different steps)."""
    torch.manual_seed(0)
    env = gdrl.GuideDogEnv(batch_size=[4], lidar={"compile": False})
    driver = actor(env, FASTER, IDLE)

    def always_shielded(td):
        td = driver(td)
        td.set("shielded", torch.ones(td.batch_size[0], 1, dtype=torch.bool))
        return td

    results = run_episodes(env, always_shielded, max_steps=80)
    steps = [r.steps for r in results]
    assert len(set(steps)) > 1, steps  # the worlds end apart: the mask matters
    assert [r.shield_interventions for r in results] == steps
