"""The crowd shield (gdrl.shield, ``knows="crowd"``) on scenes with known answers: the pair
driving at a standing person stops short of them, where the map shield drives into them; the
rule is the velocity obstacle's (a body within the margin of a person walking on, and closer
than the pair standing still would be), checked against hand-placed people."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from gdrl.baselines.model import model_state
from gdrl.evaluation import run_episodes
from gdrl.shield import Shield
from tests.test_baselines import PersonStandsThere, corridor_with_a_person
from tests.test_shield import FASTER, IDLE, LEFT, RIGHT, actor, room


@pytest.mark.parametrize("knows", ["map", "crowd"])
def test_the_crowd_shield_stops_short_of_a_person_the_map_shield_drives_into(tmp_path, knows):
    """A 2.4 m corridor, a person standing on its centre line 3.5 m ahead, an agent that only
    wants to go faster: the map shield, blind to people, lets it drive into them; the crowd
    shield keeps every body of the pair more than 0.1 m off them."""
    env, place = corridor_with_a_person(tmp_path, actions="stop")
    shield = Shield(actor(env, FASTER, IDLE), env, knows=knows, horizon=12, primitives=2)
    (result,) = run_episodes(env, PersonStandsThere(shield, env, place), max_steps=40)
    if knows == "map":
        assert result.pedestrian_collision and result.min_pedestrian_distance_m < 0
    else:
        assert not result.pedestrian_collision and not result.robot_collision
        assert result.min_pedestrian_distance_m > 0.1, result.min_pedestrian_distance_m
        assert result.shield_interventions > 0


def test_the_crowd_shield_keeps_the_map_shields_rule(tmp_path):
    """The map shield's wall scene (``test_shield``) with a person far off in a corner: the
    crowd shield drives the pair turned at the wall on along it, as the map shield does."""
    env = room(tmp_path, start=[3.0, 1.2, 0.0], pedestrians={"count": 1, "speed": [0.01, 0.01]})
    env.reset()

    def place(td):
        env.crowd.position[:] = torch.tensor([9.0, 9.0])
        env.crowd.goal = env.crowd.position.clone()
        env.crowd.velocity.zero_()

    shield = Shield(actor(env, RIGHT, FASTER, IDLE), env, knows="crowd", horizon=12, primitives=2)
    (result,) = run_episodes(env, PersonStandsThere(shield, env, place), max_steps=15)
    assert not (result.robot_collision or result.follower_collision or result.cane_collision)
    assert not result.jackknife and result.timeout and result.shield_interventions > 0


def people(shield, x, y, vx=0.0, vy=0.0, radius=0.25) -> TensorDict:
    """One person at (x, y) walking at (vx, vy), seen by a pair whose rollout began at the
    origin facing +x, the cane straight behind."""
    centres, velocity = torch.tensor([[[x, y]]]), torch.tensor([[[vx, vy]]])
    return shield.crowd(centres, velocity, torch.tensor([[radius]]), torch.zeros(1, 4))


def test_the_rule_is_the_velocity_obstacles(tmp_path):
    """The robot (0.70 m long) starts at the origin facing +x, its front face at x = 0.35 m;
    at step 2 (1 s) the rollout has put it 0.5 m on, its front at 0.85 m. A person 0.25 m in
    radius, where they are at that step:

    * standing with their centre at 1.3 m: 0.2 m from the moved robot, inside the 0.3 m margin,
      and closer than the 0.7 m a standing pair keeps: the rollout breaks the rule;
    * at 1.8 m: 0.7 m away, outside the margin;
    * walking into the path from 1 m aside at 1 m/s: at 1.3 m by then; not walking, 1 m aside;
    * walking at a pair that stands, to 0.1 m off: as close as standing, so theirs to avoid."""
    env, _ = corridor_with_a_person(tmp_path, actions="stop")
    assert env.dt == 0.5 and env.robot.length / 2 == pytest.approx(0.35)
    shield = Shield(actor(env, IDLE), env, knows="crowd", horizon=12, primitives=2, margin=0.3)
    moved, standing = torch.tensor([[0.5, 0.0, 0.0, 0.0]]), torch.zeros(1, 4)

    def intrudes(state, *person, **motion):
        return bool(shield._intrudes(state, people(shield, *person, **motion), step=2))

    assert intrudes(moved, 1.3, 0.0)
    assert not intrudes(moved, 1.8, 0.0)
    assert intrudes(moved, 1.3, -1.0, vy=1.0)
    assert not intrudes(moved, 1.3, -1.0)
    assert not intrudes(standing, 1.2, 0.0, vx=-0.5)  # 0.1 m off by then, the pair standing
    assert intrudes(moved, 1.8, 0.0, vx=-0.5)
    narrow = Shield(actor(env, IDLE), env, knows="crowd", margin=0.1)
    assert not narrow._intrudes(moved, people(narrow, 1.3, 0.0), step=2)  # 0.2 m off: outside


@pytest.mark.parametrize("people_horizon, steps", [(None, list(range(1, 13))), (3, [1, 2, 3])])
def test_the_people_are_predicted_over_the_people_horizon_only(tmp_path, people_horizon, steps):
    """Every step of the rollout up to ``people_horizon`` (the whole horizon by default) is
    checked against the people, repeated to match the rollouts of that step."""
    env, _ = corridor_with_a_person(tmp_path, actions="stop")
    shield = Shield(
        actor(env, IDLE),
        env,
        knows="crowd",
        horizon=12,
        primitives=2,
        people_horizon=people_horizon,
    )
    seen = []

    def spy(state, crowd, step):
        seen.append(step)
        assert state.shape[0] == crowd.batch_size[0] == 5 ** (1 + (step > 1) + (step > 6))
        return torch.zeros(state.shape[0], dtype=torch.bool)

    shield._intrudes = spy
    assert shield.safe_actions(env.reset()).all()
    assert seen == steps


def test_crowd_shield_settings_are_checked(tmp_path):
    env, _ = corridor_with_a_person(tmp_path)
    with pytest.raises(ValueError, match="shield.margin must be >= 0"):
        Shield(actor(env, IDLE), env, knows="crowd", margin=-0.1)
    with pytest.raises(ValueError, match=r"people_horizon must be in \[1, horizon = 6\]"):
        Shield(actor(env, IDLE), env, knows="crowd", horizon=6, people_horizon=7)
    with pytest.raises(ValueError, match="people_horizon"):
        Shield(actor(env, IDLE), env, knows="crowd", people_horizon=0)
    env.crowd = None
    with pytest.raises(ValueError, match="shield.knows=crowd needs people"):
        Shield(actor(env, IDLE), env, knows="crowd")
    Shield(actor(env, IDLE), env, knows="map", margin=-1.0)  # only the crowd shield reads it


def test_each_world_is_shielded_from_its_own_people(tmp_path):
    """Two worlds, the pairs at 0.12 m/s, one 1 m further on than the other: in world 0 a
    person stands 0.35 m off the robot's front, so any step forward breaks the rule and only
    braking to a standstill is safe; world 1's person is 5 m off, and its shield masks what the
    map one does."""
    env, _ = corridor_with_a_person(tmp_path, actions="stop", worlds=2)
    td = env.reset()
    for pose in ("robot_pose", "follower_pose"):  # world 1's pair 1 m further on
        td[pose][1, 0] += 1.0
    front = td["robot_pose"][:, :2] + torch.tensor([env.robot.length / 2, 0.0])
    td["pedestrian_pose"][..., :2] = (front + torch.tensor([[0.6, 0.0], [5.25, 0.0]]))[:, None]
    td["pedestrian_velocity"].zero_()
    env.crowd.radius[:] = 0.25
    crowd = Shield(actor(env, IDLE), env, knows="crowd", horizon=12, primitives=2)
    plain = Shield(actor(env, IDLE), env, knows="map", horizon=12, primitives=2)
    now = model_state(td, env)
    standing = crowd._people(td, now)["standing"]  # (2, 12, 1): each world's rim, as it stands
    assert standing.shape == (2, 12, 1)
    assert torch.allclose(standing[0], torch.tensor(0.35), atol=1e-4)
    assert torch.allclose(standing[1], torch.tensor(5.0), atol=1e-4)
    safe, walls = crowd.safe_actions(td), plain.safe_actions(td)
    assert safe[0].tolist() == [False, False, False, False, True]  # SLOWER alone
    assert torch.equal(safe[1], walls[1]) and walls[1, IDLE]


def test_the_steps_each_first_action_keeps_the_rule_are_counted(tmp_path):
    """Every rollout breaks the rule at step 4 (and keeps it after): each first action lasts 3
    steps, none is safe; with nothing broken, each lasts the whole horizon."""
    env, _ = corridor_with_a_person(tmp_path, actions="stop")
    shield = Shield(actor(env, IDLE), env, knows="crowd", horizon=12, primitives=2)
    td = env.reset()
    now = model_state(td, env)
    safe, _, lasting = shield._search(now, td["episode_index"][:, 0], shield._people(td, now))
    assert safe.all() and (lasting == 12).all()
    shield._intrudes = lambda state, crowd, step: torch.full((state.shape[0],), step == 4)
    safe, _, lasting = shield._search(now, td["episode_index"][:, 0], shield._people(td, now))
    assert not safe.any() and (lasting == 3).all()


@pytest.mark.parametrize("fallback, expected", [("policy", FASTER), ("longest", IDLE)])
def test_with_nothing_safe_the_longest_fallback_takes_what_lasts_longest(
    tmp_path, fallback, expected
):
    """No action safe, no plan: ``policy`` leaves the agent's FASTER; ``longest`` takes its best
    of the two first actions that keep the rule 7 steps (IDLE, LEFT), not FASTER's 3."""
    env, _ = corridor_with_a_person(tmp_path, actions="stop")
    shield = Shield(actor(env, FASTER, IDLE, LEFT), env, knows="crowd", fallback=fallback)

    def nothing_safe(current, episode, people=None):
        lasting = torch.tensor([[7, 7, 2, 3, 0]])  # LEFT, IDLE, RIGHT, FASTER, SLOWER
        return torch.zeros(1, 5, dtype=torch.bool), torch.zeros(1, 5, dtype=torch.long), lasting

    shield._search = nothing_safe
    out = shield(env.reset())
    assert out["action"].item() == expected and out["shielded"].item() == (expected != FASTER)
    with pytest.raises(ValueError, match="shield.fallback must be one of"):
        Shield(actor(env, IDLE), env, fallback="brake")
