"""The one safety rule: hand-made episodes for each flag, scored the same by the summary, the
comparison table, the report and the gym env; the cane's contacts in closed form."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

import gdrl
from gdrl.comparison import comparison_table
from gdrl.envs.gym import GuideDogGymEnv
from gdrl.evaluation import EpisodeResult, run_episodes, summarize
from gdrl.report import Run, bootstrap_ci, write_report
from gdrl.safety import CONTACT_FLAGS, cane_contacts, is_safe_success, safe_success_rate, touched
from gdrl.sim.collision import transform_points
from gdrl.sim.robot import GuidePair, RobotConfig
from tests.conftest import stack, write_ros_map


def episode(i: int = 0, **flags) -> EpisodeResult:
    """A goal reached in 10 steps with nothing touched, but for ``flags``."""
    row = dict(steps=10, episode_return=1.0, success=True, robot_collision=False)
    row.update(follower_collision=False, timeout=False)
    return EpisodeResult(episode=i, **{**row, **flags})


# each flag alone on an episode that reached its goal
ONE_FLAG = [episode(i, **{flag: True}) for i, flag in enumerate(CONTACT_FLAGS)]


@pytest.mark.parametrize("flag", CONTACT_FLAGS)
def test_a_goal_with_any_one_contact_is_no_safe_success(flag):
    hurt = episode(**{flag: True})
    assert hurt.success and touched(hurt) == (flag,)
    assert not is_safe_success(hurt) and not is_safe_success(hurt.row())
    assert summarize([hurt])["safe_success_rate"] == 0.0
    assert is_safe_success(episode()) and summarize([episode()])["safe_success_rate"] == 1.0


def test_the_rule_holds_whatever_the_reward_ended_on():
    """No reward ends on the cane, and ``robot_only`` none on the follower: the flags decide."""
    results = [episode(0), *ONE_FLAG, episode(9, success=False)]
    summary = summarize(results)
    assert summary["success_rate"] == pytest.approx(6 / 7)
    assert summary["safe_success_rate"] == pytest.approx(1 / 7)
    assert summary["cane_collision_rate"] == pytest.approx(1 / 7)
    assert safe_success_rate([r.row() for r in results]) == summary["safe_success_rate"]
    assert [r.outcome for r in ONE_FLAG] == [
        "robot collision",
        "goal, cane touched",
        "goal, follower collided",
        "goal, touched a person",
        "goal, jackknifed",
    ]


def test_flags_an_older_eval_json_lacks_count_as_not_touched_and_bad_input_is_refused():
    assert is_safe_success({"success": True, "follower_collision": False})
    assert is_safe_success({"success": True, "pedestrian_collision": None})
    assert not is_safe_success({"success": False})
    with pytest.raises(ValueError, match="no episodes"):
        safe_success_rate([])
    with pytest.raises(TypeError, match="mapping or a dataclass"):
        is_safe_success(True)


def test_the_comparison_table_and_the_report_score_by_the_rule(tmp_path):
    """A baseline's per-episode cells and an agent's summary: both by the one rule."""
    rows = [episode().row(), *(e.row() for e in ONE_FLAG)]  # 1 safe of 6
    baseline = Run(tmp_path, "paper", 0, {"policy": "pursuit"}, kind="baseline", episodes=rows)
    baseline.scenario = "random"
    lines = comparison_table([baseline], bootstrap_ci, lambda m, lo, hi: f"{m:.3f}")
    header = next(line for line in lines if line.startswith("| variant"))
    row = next(line for line in lines if line.startswith("| paper"))
    cells = dict(zip(header.split("|"), row.split("|"), strict=True))
    assert cells[" safe success "].strip() == f"{1 / 6:.3f}"
    assert cells[" cane coll. "].strip() == f"{1 / 6:.3f}"
    # a report re-scores each run from its episodes, whatever its summary says
    for name, flags in (("a", {}), ("b", {"cane_collision": True})):
        run = tmp_path / "runs" / name
        (run / ".hydra").mkdir(parents=True)
        reward = "paper" if name == "a" else "robot_only"
        (run / ".hydra" / "config.yaml").write_text(f"reward: {{name: {reward}}}\nseed: 0\n")
        payload = {"summary": {"safe_success_rate": 1.0}, "episodes": [episode(**flags).row()]}
        (run / "eval.json").write_text(json.dumps(payload, default=float))
    report = write_report(tmp_path / "runs").read_text()
    assert "| safe_success_rate | 1.000 | 0.000 |" in report


def room(tmp_path, pillar=None):
    img = np.zeros((100, 100), dtype=bool)  # 10 m x 10 m at 0.1 m, top row first
    img[[0, -1], :] = True
    img[:, [0, -1]] = True
    if pillar is not None:
        (r0, r1), (c0, c1) = pillar
        img[r0:r1, c0:c1] = True
    return write_ros_map(tmp_path, img, resolution=0.1)


def test_the_cane_touches_what_lies_across_it_and_the_bodies_do_not():
    """A pair facing +x at (5, 5), hitch 0.35 m behind the centre, the cane to x = 3.9 (the
    follower's rim): a wall cell under the cane's middle is hit by the cane alone; a person of
    radius 0.2 m 0.3 m beside the cane's middle is 0.1 m from it."""
    grid = np.zeros((100, 100), dtype=bool)  # 10 m at 0.1 m, row = y
    grid[50, 42] = True  # the cell x in [4.2, 4.3), y in [5.0, 5.1)
    grids = stack(grid, resolution=0.1)
    pair = GuidePair(RobotConfig(), spacing=0.05)
    # on it; 0.5 m beside; the robot turned 0.3 rad, the cane still along x from (4.65, 5.05)
    turned = [4.65 + 0.35 * math.cos(0.3), 5.05 + 0.35 * math.sin(0.3), 0.3, 0.0]
    state = torch.tensor([[5.0, 5.05, 0.0, 0.0], [5.0, 5.55, 0.0, 0.0], turned])
    contact = cane_contacts(pair, grids, torch.zeros(3, dtype=torch.long), state)
    assert contact["obstacle"].tolist() == [True, False, True]
    robot, follower = pair.collisions(grids, torch.zeros(3, dtype=torch.long), state)
    assert not robot.any() and not follower.any()
    state = state[:2]
    people = (torch.tensor([[[4.25, 5.35]], [[4.25, 6.25]]]), torch.full((2, 1), 0.2))
    contact = cane_contacts(pair, grids, torch.zeros(2, dtype=torch.long), state, people)
    assert contact["person_gap"].tolist() == pytest.approx([0.1, 0.5], abs=1e-5)
    assert not contact["person"].any()
    people = (torch.tensor([[[4.25, 5.2]], [[4.25, 5.7]]]), torch.full((2, 1), 0.2))
    assert cane_contacts(pair, grids, torch.zeros(2, dtype=torch.long), state, people)[
        "person"
    ].all()
    with pytest.raises(ValueError, match="pair states"):
        cane_contacts(pair, grids, torch.zeros(2, dtype=torch.long), state[:, :3])


def test_the_gym_env_scores_an_episode_by_the_rule(tmp_path):
    """Straight to a goal 5 m ahead in an empty room: a safe success; the same with a person
    standing on the cane's line, whom only the cane touches: a goal, no safe success."""
    kwargs = dict(scenario="map", map_file=room(tmp_path), start=[2.55, 5.05, 0.0])
    kwargs.update(goal=[7.55, 5.05], lidar={"compile": False}, pool_size=1)

    def drive(env, person=None):
        _, info = env.reset(seed=0)
        if person is not None:
            crowd = env.env.crowd
            crowd.position[:] = torch.tensor(person)
            crowd.goal, crowd.velocity = crowd.position.clone(), torch.zeros_like(crowd.velocity)
            crowd.radius[:] = 0.2
        seen, people, done = [], [], False
        while not done:
            _, _, terminated, truncated, info = env.step(3)  # FASTER
            seen.append(info["cane_collision"])
            people.append(info["pedestrian_collision"])
            if person is not None:  # the person steps aside, to a corner, once touched
                env.env.crowd.position[:] = torch.tensor([8.5, 8.5])
                env.env.crowd.goal = env.env.crowd.position.clone()
            done = terminated or truncated
        assert not any(people)
        return info, seen

    info, seen = drive(GuideDogGymEnv(**kwargs))
    assert info["success"] and info["safe_success"] and not any(seen)
    crowded = GuideDogGymEnv(**kwargs, pedestrians={"count": 1, "speed": [0.01, 0.01]})
    info, seen = drive(crowded, person=[1.8, 5.05])  # 0.4 m behind the robot, 0.7 m ahead of
    assert seen[0] and not any(seen[1:])  # the follower's rim: on the cane only, at step 1
    assert info["success"] and not info["safe_success"]


def left(td):
    """Always LEFT: an arc of the env's turn radius at the slowest speed."""
    td.set("action", torch.zeros(td.batch_size, dtype=torch.long))
    return td


def arc_env(map_file, **kwargs):
    """One pair at (5, 3) facing +x in a 10 m room, turning left on arcs of 1.8 m; no reward
    term ends the episode on the follower, so a contact changes nothing of the path."""
    ends = {"terminate_on_follower_collision": False, "terminate_on_jackknife": False}
    return gdrl.GuideDogEnv(
        batch_size=[1], scenario="map", map_file=map_file, start=[5.0, 3.0, 0.0], goal=[2.0, 8.0],
        actions={"turn_model": "arc", "turn_radius": 1.8}, lidar={"compile": False},
        reward=ends, max_steps=60, **kwargs,
    )  # fmt: skip


def cane_only_cell(env) -> tuple[int, int]:
    """A cell that the cane crosses on the arc, with no cell within one of it under the robot
    or the follower: (row, col)."""
    td = env.rollout(60, left, break_when_any_done=False)["next"]
    state = torch.cat((td["robot_pose"], td["follower_pose"][..., 2:]), -1).reshape(-1, 4)
    grids, pair = env.pool.grids, env.pair
    index = torch.zeros(state.shape[0], dtype=torch.long)
    bodies = torch.cat(pair.body_points(state), dim=1)
    cane = transform_points(pair.cane_points, pair.cane_pose(state))
    h, w = grids.shape
    near = torch.zeros(h * w, dtype=torch.bool)
    near[grids.flat_index(index, bodies)[0].flatten()] = True
    near = torch.nn.functional.max_pool2d(near.view(1, h, w).float(), 3, 1, 1).bool().flatten()
    crossed = grids.flat_index(index, cane)[0].flatten()
    alone = crossed[~near[crossed]]
    assert alone.numel(), "the cane never leaves the bodies' cells on this arc"
    return divmod(int(alone[0]), w)


def test_the_evaluation_counts_a_pole_only_the_cane_touches(tmp_path):
    """On a left arc the cane sweeps between the robot's and the follower's circles: a pole
    there is touched by the cane alone. The evaluation flags it (the env does not check the
    cane by default); the env checking its cane (``collide_cane``, as part of the follower)
    agrees: the same episode, a follower contact."""
    (tmp_path / "empty").mkdir()
    row, col = cane_only_cell(arc_env(room(tmp_path / "empty")))
    pole = room(tmp_path, pillar=((99 - row, 100 - row), (col, col + 1)))  # image rows top first
    (result,) = run_episodes(arc_env(pole), left, max_steps=60)
    assert result.cane_collision and not result.follower_collision and not result.robot_collision
    assert not is_safe_success(result) and result.outcome == "cane collision"
    (checked,) = run_episodes(arc_env(pole, collide_cane=True), left, max_steps=60)
    assert checked.follower_collision and not checked.robot_collision
    assert checked.steps == result.steps
    (empty,) = run_episodes(arc_env(room(tmp_path / "empty")), left, max_steps=60)
    assert not empty.cane_collision


def test_the_gap_of_each_body_to_a_person_known_answers():
    """A pair at the origin facing +x: robot 0.7 x 0.5 m, hitch at x = -0.35, cane to x = -1.6,
    follower (0.25 m) at x = -1.85; people of radius 0.2 m."""
    from gdrl.safety.people import body_gaps

    pair = GuidePair(RobotConfig(), spacing=0.05)
    state = torch.zeros(1, 4)
    people = torch.tensor([[[1.0, 0.0], [-1.0, 0.5], [-1.85, 1.0], [0.0, -0.5]]])
    gaps = body_gaps(pair, state, people, torch.full((1, 4), 0.2))
    corners = [math.hypot(0.65, 0.25) - 0.2, math.hypot(1.5, 0.75) - 0.2]  # nearest: a corner
    assert gaps["robot"][0].tolist() == pytest.approx([0.45, *corners, 0.05], abs=1e-6)
    assert gaps["cane"][0, 1] == pytest.approx(0.3, abs=1e-5)
    assert gaps["follower"][0, 2] == pytest.approx(0.55, abs=1e-5)
    assert gaps["follower"][0, 0] == pytest.approx(2.85 - 0.45, abs=1e-5)


def driven(robot_x, person_x, dt=0.5):
    """One episode on the x axis: the pair's centre and one person's (radius 0.2 m) at each pose,
    and a second person far away."""
    t = len(robot_x)
    states = torch.zeros(1, t, 4)
    states[0, :, 0] = torch.tensor(robot_x)
    people = torch.zeros(1, t, 2, 2)
    people[0, :, 0, 0] = torch.tensor(person_x)
    people[0, :, 1] = torch.tensor([10.0, 10.0])
    return states, people


def test_who_touched_whom_at_fault_and_intrusions_of_hand_made_episodes():
    """The pair driving 0.2 m a step at a standing person 1.2 m ahead: its front's gap goes
    0.65, 0.45 (into the personal space), 0.25, 0.05, -0.15 (a contact, its own move). A person
    walking the same way at a standing pair: the same gaps, the same contact, not at fault."""
    from gdrl.safety.people import people_metrics

    pair = GuidePair(RobotConfig(), spacing=0.05)
    radii, within = torch.full((1, 2), 0.2), torch.ones(1, 4, dtype=torch.bool)
    for robot_x, person_x, fault in (
        ([0.0, 0.2, 0.4, 0.6, 0.8], [1.2] * 5, True),
        ([0.0] * 5, [1.2, 1.0, 0.8, 0.6, 0.4], False),
    ):
        states, people = driven(robot_x, person_x)
        got = people_metrics(pair, states, people, radii, within, 0.5)
        assert got["pedestrian_collision_robot"].tolist() == [True]
        assert not got["pedestrian_collision_cane"].any()
        assert not got["pedestrian_collision_follower"].any()
        assert got["pedestrian_at_fault"].tolist() == [fault]
        assert got["intrusions_per_s"].tolist() == pytest.approx([1 / 2.0])  # 1 entry in 2 s
    # the same drive cut before the contact: no contact, no fault
    early = people_metrics(pair, states, people, radii, torch.tensor([[1, 1, 1, 0]]).bool(), 0.5)
    assert not early["pedestrian_collision_robot"].any() and not early["pedestrian_at_fault"].any()
    rows = dict(steps=4, episode_return=0.0, success=False, robot_collision=False)
    rows.update(follower_collision=False, timeout=True, pedestrian_collision=True)
    results = [
        EpisodeResult(episode=i, pedestrian_collision_robot=True, pedestrian_at_fault=f, **rows)
        for i, f in enumerate((True, False))
    ]
    untouched = {**rows, "pedestrian_collision": False, "pedestrian_collision_robot": False}
    untouched["pedestrian_at_fault"] = False
    summary = summarize([*results, EpisodeResult(episode=2, **untouched)])
    assert summary["pedestrian_at_fault_share"] == 0.5  # of the episodes with a contact
    assert summary["pedestrian_collision_robot_rate"] == pytest.approx(2 / 3)
