"""Pedestrians: the social force in closed form, ray-disc hits against a brute-force cast, and
the env's crowd (walls never entered, seen by the LiDAR, collisions, a static world unchanged)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

import gdrl
from gdrl.safety import is_safe_success
from gdrl.sim import kernels
from gdrl.sim.crowd import (
    PedestrianConfig,
    box_clearance,
    disc_clearance,
    ray_disc_ranges,
    social_forces,
)
from tests.conftest import write_ros_map

CFG = PedestrianConfig(count=2)


def test_a_lone_pedestrian_accelerates_towards_its_goal_at_v0_over_tau():
    position = torch.zeros(1, 1, 2)
    goal = torch.tensor([[[0.0, 5.0]]])
    accel = social_forces(
        position,
        torch.zeros(1, 1, 2),
        goal,
        torch.tensor([[1.2]]),
        CFG,
        wall_distance=torch.full((1, 1), 100.0),
        wall_normal=torch.zeros(1, 1, 2),
    )
    assert torch.allclose(accel, torch.tensor([[[0.0, 1.2 / 0.5]]]), atol=1e-6)


@pytest.mark.parametrize("d", [0.8, 3.5, 3.7])
def test_a_standing_neighbour_repels_with_v0_over_sigma_exp_minus_distance(d):
    """b = |r| for a source at rest, so f = V0 / sigma exp(-|r| / sigma) along r; a pedestrian
    ahead (in view) counts fully, one behind by c = 0.5. Past the cutoff of 12 sigma (3.6 m)
    the force is 0, in the tensor code and in the kernel."""
    position = torch.tensor([[[0.0, 0.0], [d, 0.0]]])
    goals = torch.tensor([[[-5.0, 0.0], [5.0, 0.0]]])  # both walk away from each other
    accel = social_forces(
        position,
        torch.zeros(1, 2, 2),
        goals,
        torch.zeros(1, 2),  # preferred speed 0: only the repulsion (and -v / tau = 0)
        CFG,
        wall_distance=torch.full((1, 2), 100.0),
        wall_normal=torch.zeros(1, 2, 2),
    )
    magnitude = 2.1 / 0.3 * math.exp(-d / 0.3) if d < 3.6 else 0.0
    # each has the other behind it: weight c = 0.5, pushed apart along x
    expected = torch.tensor([[-0.5 * magnitude, 0.0], [0.5 * magnitude, 0.0]])
    assert torch.allclose(accel[0], expected, atol=1e-5, rtol=1e-4)
    # the kernel's functions, run as Python (numba compiles the same code)
    from gdrl.sim.kernels.crowd import accelerate, load_sources

    sources = np.zeros((2, 8), dtype=np.float32)
    arrays = [t.numpy() for t in (position, torch.zeros(1, 2, 2), goals, torch.zeros(1, 2))]
    p = kernels.crowd_parameters(CFG)
    load_sources(0, arrays[0], arrays[1], np.zeros((1, 0, 4), np.float32), p, sources)
    got = [accelerate(0, a, *arrays, sources, (np.float32(100.0), 0.0, 0.0), p) for a in (0, 1)]
    assert np.allclose(got, expected.numpy(), atol=1e-5, rtol=1e-4)


def test_a_source_walking_closer_repels_from_beyond_the_cutoff_distance():
    """A source 4 m away (past 12 sigma = 3.6 m) walking at 1 m/s towards the pedestrian looks
    2 m ahead: q = 2 m, so b = sqrt((4 + 2)^2 - 2^2) / 2 = 2.83 m, inside the cutoff. Its force
    is not zero, and the kernel's pair skip (|r| > |s| + 3.6 m) must not drop it."""
    position = torch.tensor([[[4.0, 0.0]]])
    source = (torch.zeros(1, 1, 2), torch.tensor([[[1.0, 0.0]]]))
    goal = torch.tensor([[[10.0, 0.0]]])
    walls = dict(wall_distance=torch.full((1, 1), 100.0), wall_normal=torch.zeros(1, 1, 2))
    accel = social_forces(position, torch.zeros(1, 1, 2), goal, torch.zeros(1, 1), CFG,
                          others=source, **walls)  # fmt: skip
    b = math.sqrt(6.0**2 - 2.0**2) / 2
    grad = 6.0 * 2.0 / (4 * b)  # (|r| + |q|) |r/|r| + q/|q|| / (4 b), both unit vectors along x
    magnitude = 2.1 / 0.3 * math.exp(-b / 0.3) * grad * 0.5  # from behind: weight c
    assert accel[0, 0, 0].item() == pytest.approx(magnitude, rel=1e-4)
    assert magnitude > 1e-4
    from gdrl.sim.kernels.crowd import accelerate, load_sources

    p = kernels.crowd_parameters(CFG)
    sources = np.zeros((2, 8), dtype=np.float32)
    arrays = [t.numpy() for t in (position, torch.zeros(1, 1, 2), goal, torch.zeros(1, 1))]
    others = torch.cat(source, dim=-1).numpy()
    load_sources(0, arrays[0], arrays[1], others, p, sources)
    got = accelerate(0, 0, *arrays, sources, (np.float32(100.0), 0.0, 0.0), p)
    assert got[0] == pytest.approx(magnitude, rel=1e-4)


def test_the_cached_gaps_and_poses_match_a_fresh_computation_after_partial_resets(tmp_path):
    """The crowd keeps the last contacts' gaps and the poses across resets of some worlds; they
    must equal what a fresh computation gives, step after step."""
    from gdrl.envs.crowd import _pose

    env = room_env(tmp_path)
    td = env.reset()
    g = torch.Generator().manual_seed(0)
    partial = 0
    for _ in range(40):
        td["action"] = torch.randint(env.n_actions, (6,), generator=g)
        out, td = env.step_and_maybe_reset(td)
        done = out["next", "done"]
        partial += int(done.any() and not done.all())
        crowd = env.crowd
        gap = crowd._pair_gap(env.pair, env._state)
        assert torch.allclose(td["pedestrian_clearance"][:, 0], gap)
        assert torch.equal(td["pedestrian_pose"], _pose(crowd.position, crowd.velocity, crowd.goal))
    assert partial >= 3  # the cache met resets of some worlds, not all


def test_walls_push_along_their_normal_with_u0_over_r():
    accel = social_forces(
        torch.zeros(1, 1, 2),
        torch.zeros(1, 1, 2),
        torch.zeros(1, 1, 2),
        torch.zeros(1, 1),
        CFG,
        wall_distance=torch.tensor([[0.1]]),
        wall_normal=torch.tensor([[[0.0, 1.0]]]),
    )
    assert torch.allclose(accel[0, 0], torch.tensor([0.0, 10.0 / 0.2 * math.exp(-0.5)]), atol=1e-4)


def test_ray_disc_hits_match_a_brute_force_cast():
    gen = torch.Generator().manual_seed(0)
    origins = torch.rand(16, 2, generator=gen) * 4
    angles = torch.rand(16, 32, generator=gen) * 2 * math.pi
    centres = torch.rand(16, 5, 2, generator=gen) * 8 - 2
    radii = 0.2 + 0.3 * torch.rand(16, 5, generator=gen)
    exact = ray_disc_ranges(origins, angles, centres, radii, max_range=10.0)
    t = torch.arange(0, 10.0, 1e-3)  # march every ray in 1 mm steps
    direction = torch.stack((torch.cos(angles), torch.sin(angles)), -1)
    points = origins[:, None, None] + t[None, None, :, None] * direction[:, :, None]  # (B,R,T,2)
    inside = (points[:, :, :, None] - centres[:, None, None]).norm(dim=-1) <= radii[:, None, None]
    any_inside = inside.any(-1)
    first = torch.where(any_inside.any(-1), t[any_inside.float().argmax(-1)], 10.0)
    assert torch.allclose(exact, first, atol=2e-3)


def test_ray_disc_known_answers():
    origins = torch.zeros(1, 2)
    angles = torch.tensor([[0.0, math.pi / 2, math.pi]])
    centres = torch.tensor([[[3.0, 0.0]]])
    ranges = ray_disc_ranges(origins, angles, centres, torch.tensor([[0.5]]), max_range=10.0)
    assert ranges.tolist() == [[2.5, 10.0, 10.0]]  # ahead: hit at 2.5 m; aside and behind: none
    inside = ray_disc_ranges(origins, angles, torch.zeros(1, 1, 2), torch.ones(1, 1), 10.0)
    assert inside.tolist() == [[0.0, 0.0, 0.0]]
    gap = disc_clearance(torch.tensor([[[0.0, 0.0], [1.0, 0.0]]]), centres, torch.tensor([[0.5]]))
    assert gap.tolist() == [1.5]


def test_box_clearance_known_answers_and_sampled_rectangle():
    """A 1 m x 0.5 m robot heading along +y: a disc 1 m to its left (world -x) is 0.75 m from its
    side, less 0.25 m of radius; one ahead at 2 m is 1.5 m from its front; one on its centre is
    inside by half its width plus the radius. Random discs agree with a dense sampling."""
    pose = torch.tensor([[0.0, 0.0, math.pi / 2]])
    radius = torch.tensor([[0.25]])
    for centre, gap in (([-1.0, 0.0], 0.5), ([0.0, 2.0], 1.25), ([0.0, 0.0], -0.5)):
        got = box_clearance(pose, 0.5, 0.25, torch.tensor([[centre]]), radius)
        assert got.item() == pytest.approx(gap, abs=1e-6)
    from gdrl.sim.collision import rectangle_points, transform_points

    g = torch.Generator().manual_seed(3)
    poses, centres = torch.randn(64, 3, generator=g), 2 * torch.randn(64, 4, 2, generator=g)
    radii = torch.rand(64, 4, generator=g) * 0.3
    points = transform_points(rectangle_points(1.0, 0.5, 0.002), poses)
    sampled = disc_clearance(points, centres, radii)
    outside = sampled > 0
    exact = box_clearance(poses, 0.5, 0.25, centres, radii)
    assert torch.allclose(exact[outside], sampled[outside], atol=1e-3)
    assert (exact[~outside] <= 0).all()


def room_env(tmp_path, count=4, env_kwargs=None, **extra):
    import numpy as np

    img = np.zeros((80, 120), dtype=bool)  # 12 m x 8 m at 0.1 m
    img[[0, -1], :] = True
    img[:, [0, -1]] = True
    img[30:50, 55:65] = True  # a pillar in the middle
    path = write_ros_map(tmp_path, img, resolution=0.1)
    return gdrl.GuideDogEnv(
        batch_size=[6],
        pool_size=6,
        scenario="map",
        map_file=path,
        pedestrians={"count": count, **extra},
        lidar={"compile": False},
        **(env_kwargs or {}),
    )


def test_pedestrians_never_enter_walls_and_start_clear_of_the_pair_and_apart(tmp_path):
    from gdrl.sim.collision import disc_points

    env = room_env(tmp_path)
    td = env.reset()
    robot, follower = env.pair.body_points(
        torch.cat((td["robot_pose"], td["follower_pose"][:, 2:]), -1)
    )
    pair = torch.cat((robot, follower), 1)
    start = td["pedestrian_pose"][..., :2]
    assert (torch.cdist(start, pair).amin(-1) >= 1.0).all()
    # and 0.1 m apart from each other, disc to disc
    radius = env.crowd.radius  # (B, N)
    apart = torch.cdist(start, start) - radius.unsqueeze(2) - radius.unsqueeze(1)
    assert (apart + torch.eye(start.shape[1]) * 1e9 >= 0.1 - 1e-5).all()
    rollout = env.rollout(200, break_when_any_done=False, auto_reset=False, tensordict=td)
    pose = rollout["next", "pedestrian_pose"]  # (B, T, N, 3)
    rim = disc_points(1.0, 0.05)  # unit disc points, scaled per pedestrian
    points = pose[..., None, :2] + radius[:, None, :, None, None] * rim  # (B, T, N, P, 2)
    b = points.shape[0]
    map_index = env.pool.map_index[rollout["episode_index"][:, 0, 0]]
    occupied = env.pool.grids.is_occupied(map_index, points.reshape(b, -1, 2))
    assert not occupied.any()
    speed = rollout["next", "pedestrian_velocity"].norm(dim=-1)
    assert speed.mean() > 0.3  # they walk


def test_the_lidar_sees_a_pedestrian_in_front_of_the_robot(tmp_path):
    """A 0.3 m pedestrian 2 m ahead: beam 0 reads 1.7 m (with the sensor's 0.01 m noise), the
    beam behind does not see it; the env's own scan, not only the cast."""
    env = room_env(tmp_path, count=1)
    td = env.reset()
    pose = td["robot_pose"]
    ahead = pose[:, :2] + 2.0 * torch.stack((torch.cos(pose[:, 2]), torch.sin(pose[:, 2])), -1)
    env.crowd.position = ahead.unsqueeze(1)
    env.crowd.radius = torch.full((6, 1), 0.3)
    ranges = env.crowd.occlude(pose, env.beams, torch.full((6, 64), 10.0), 10.0)
    assert torch.allclose(ranges[:, 0], torch.full((6,), 1.7), atol=1e-5)  # beam 0 is ahead
    assert (ranges[:, 32] == 10.0).all()  # behind: nothing
    walls = env._scan(pose, env.pool.map_index[td["episode_index"][:, 0]], noise=False)
    env._sense()
    seen = env._lidar_ranges
    assert torch.allclose(seen[:, 0], torch.minimum(walls[:, 0], torch.tensor(1.7)), atol=0.05)
    assert torch.allclose(seen[:, 32], walls[:, 32], atol=0.05)


def test_touching_a_pedestrian_is_a_collision_and_can_end_the_episode(tmp_path):
    env = room_env(tmp_path, count=1, speed=(0.01, 0.01))
    env.reward_config.terminate_on_pedestrian_collision = True
    td = env.reset()
    env.crowd.position = td["robot_pose"][:, None, :2].clone()  # on the robot
    env.crowd.goal = env.crowd.position.clone()
    td["action"] = torch.ones(6, dtype=torch.long)
    out = env.step(td)["next"]
    assert out["collision", "pedestrian"].all() and out["terminated"].all()
    assert (out["pedestrian_clearance"] < 0).all()
    assert (out["reward_terms", "pedestrian_collision"] == 1).all()
    assert (out["reward_terms", "pedestrian_proximity"] == 1).all()


def test_a_static_world_has_no_pedestrian_keys():
    env = gdrl.GuideDogEnv(batch_size=[2], pool_size=2, lidar={"compile": False})
    td = env.reset()
    assert env.crowd is None and "pedestrian_pose" not in td.keys()
    assert "pedestrian" not in td["collision"].keys()
    assert "pedestrian_collision" not in td["reward_terms"].keys()


@pytest.mark.parametrize(
    "pedestrians, message",
    [
        ({"count": -1}, "env.pedestrians.count"),
        ({"count": 2, "speed": [-0.5, 1.0]}, "env.pedestrians.speed"),
        ({"count": 2, "radius": [0.3, 0.2]}, "env.pedestrians.radius"),
        ({"count": 2, "radius": [5.0, 5.0]}, "no free cell"),
        ({"count": 2, "model": "vicsek"}, "env.pedestrians.model"),
        ({"count": 2, "layout": "ring"}, "env.pedestrians.layout"),
        ({"count": 2, "layout": "circle", "circle_radius": 0.0}, "env.pedestrians.circle_radius"),
        ({"count": 2000}, "do not fit"),
    ],
)
def test_bad_pedestrian_settings_name_the_key(pedestrians, message):
    with pytest.raises(ValueError, match=message):
        gdrl.GuideDogEnv(
            batch_size=[2], pool_size=2, pedestrians=pedestrians, lidar={"compile": False}
        )


def test_a_baseline_is_evaluated_among_pedestrians(tmp_path):
    """The evaluation reports the pedestrian metrics, keeps their paths for the pictures and
    animates them."""
    import json

    from gdrl.evaluate import evaluate_policy
    from tests.conftest import composed

    cfg = composed(
        "policy=pursuit",
        "env.lidar.compile=false",
        "env.pedestrians.count=3",
        config_name="evaluate",
    )
    summary = evaluate_policy(
        cfg, tmp_path, episodes=2, max_steps=30, plot_episodes=1, animate=(0,)
    )
    for key in ("pedestrian_collision_rate", "min_pedestrian_distance_m", "discomfort_rate"):
        assert key in summary
    assert 0 <= summary["discomfort_rate"] <= 1
    written = json.loads((tmp_path / "eval.json").read_text())
    path = written["trajectories"][0]
    assert len(path["pedestrian_xy"]) == len(path["robot_xy"])
    assert len(path["pedestrian_xy"][0]) == 3
    assert (tmp_path / "episode_0.gif").is_file() and (tmp_path / "trajectories.png").is_file()


def test_who_touched_a_pedestrian_agrees_with_the_env(tmp_path):
    """The evaluation's per-body contacts with people (gdrl.safety.people) against the env's own
    flag (robot or follower), among 8 people in a small room, where most episodes touch one."""
    from gdrl.baselines import PursuitPolicy
    from gdrl.evaluation import run_episodes

    env = room_env(tmp_path, count=8)
    results = run_episodes(env, PursuitPolicy.for_env(env), max_steps=120)
    assert sum(r.pedestrian_collision for r in results) >= 4
    for r in results:
        assert r.pedestrian_collision == (
            r.pedestrian_collision_robot or r.pedestrian_collision_follower
        )
        assert r.intrusions_per_s > 0
        assert not (r.pedestrian_collision and is_safe_success(r))
        assert r.cane_collision or not r.pedestrian_collision_cane  # a person on the cane counts
    assert any(r.pedestrian_collision_cane for r in results)


def test_the_pedestrian_metrics_of_hand_made_episodes():
    """Per episode, over its own steps only: a person touched, the smallest gap [m] and the share
    of steps closer than 0.2 m; over episodes, the touched share, the smallest gap and the mean
    share."""
    from tensordict import TensorDict

    from gdrl.evaluation import EpisodeResult, _pedestrian_metrics, summarize

    gap = torch.tensor([[1.0, 0.15, -0.1, 0.5], [0.3, 0.25, 0.19, -2.0]])  # (n, T) [m]
    touched = gap < 0
    within = torch.tensor([[True, True, True, False], [True, True, True, False]])
    nxt = TensorDict(
        {
            "pedestrian_clearance": gap.unsqueeze(-1),
            "collision": {"pedestrian": touched[..., None]},
        },
        batch_size=[2, 4],
    )
    metrics = _pedestrian_metrics(nxt, within)
    assert metrics["pedestrian_collision"].tolist() == [True, False]  # the 2nd, after its end
    assert metrics["min_pedestrian_distance_m"].tolist() == pytest.approx([-0.1, 0.19])
    assert metrics["discomfort_rate"].tolist() == pytest.approx([2 / 3, 1 / 3])
    rows = dict(steps=3, episode_return=0.0, success=True, robot_collision=False)
    rows.update(follower_collision=False, timeout=False)
    results = [
        EpisodeResult(
            episode=i, pedestrian_collision=bool(metrics["pedestrian_collision"][i]),
            min_pedestrian_distance_m=float(metrics["min_pedestrian_distance_m"][i]),
            discomfort_rate=float(metrics["discomfort_rate"][i]), **rows,
        )
        for i in range(2)
    ]  # fmt: skip
    summary = summarize(results)
    assert summary["pedestrian_collision_rate"] == 0.5
    assert summary["min_pedestrian_distance_m"] == pytest.approx(-0.1)
    assert summary["discomfort_rate"] == pytest.approx(0.5)
    assert summary["safe_success_rate"] == 0.5  # the goal reached after touching a person: unsafe
    assert "pedestrian_collision_rate" not in summarize([EpisodeResult(episode=0, **rows)])


def test_the_nearest_pedestrians_observation_and_the_frames(tmp_path):
    """vector_pedestrians: the vector, then the k nearest (position, relative velocity) in the
    robot frame, nearest first, known answers: a person standing 2 m ahead reads (2, 0) and
    closes at the robot's speed; one 1 m to the left walking at the robot at 1 m/s reads (0, 1)
    and (-v, -1); one 5 m behind is not among the 2 nearest. The frames draw pedestrians with a
    value of their own."""
    from gdrl.sim.raster import PEDESTRIAN

    nearest_two = {"observation": "vector_pedestrians", "observed_pedestrians": 2}
    env2 = room_env(tmp_path, count=3, env_kwargs=nearest_two)
    td = env2.reset()
    beams, cfg = env2.config.lidar.beams, env2.config
    assert td["observation"].shape == (6, beams + 7 + 8)
    pose, v = td["robot_pose"], td["speed"][:, 0]
    ahead = torch.stack((torch.cos(pose[:, 2]), torch.sin(pose[:, 2])), -1)
    left = torch.stack((-ahead[:, 1], ahead[:, 0]), -1)
    xy = pose[:, :2]
    env2.crowd.position = torch.stack((xy + 2 * ahead, xy - 5 * ahead, xy + left), 1)
    env2.crowd.velocity = torch.stack((0 * ahead, 0 * ahead, -left), 1)
    obs = env2._observe()["observation"][:, beams + 7 :]
    r, top = cfg.lidar.obs_range, cfg.pedestrians.speed[1]
    zero, one = torch.zeros(6), torch.ones(6)
    expected = torch.stack(
        (zero, one / r, -v / top, -one / top, 2 * one / r, zero, -v / top, zero), -1
    )
    assert torch.allclose(obs, expected, atol=1e-6)
    frames = room_env(tmp_path, count=3, env_kwargs={"observation": "frames"})
    frames.reset()
    pose = frames._state[:, :3]
    ahead = pose[:, :2] + 2.0 * torch.stack((torch.cos(pose[:, 2]), torch.sin(pose[:, 2])), -1)
    frames.crowd.position = ahead.unsqueeze(1).expand(-1, 3, -1).clone()
    pixels = frames._observe()["pixels"]
    assert (pixels == PEDESTRIAN).flatten(1).any(-1).all()


def test_in_corridors_pedestrians_walk_to_and_fro_along_the_route():
    """``routes: auto`` in a corridor: every goal is a point of the map's route (its centre
    line), each pedestrian takes the next one in its direction, both directions are walked."""
    env = gdrl.GuideDogEnv(
        batch_size=[8],
        pool_size=8,
        scenario="corridor",
        pedestrians={"count": 6},
        lidar={"compile": False},
    )
    env.reset()
    crowd, map_index = env.crowd, env.pool.map_index[env._episode]
    assert crowd.route is not None
    route = crowd.route[map_index]  # (B, T, 2)
    legs = [crowd.leg.clone()]
    for _ in range(60):  # 30 s of walking
        crowd.step(env.dt, map_index, None, env.rng)
        legs.append(crowd.leg.clone())
        off_route = (crowd.goal.unsqueeze(2) - route.unsqueeze(1)).norm(dim=-1).amin(-1)
        assert (off_route < 1e-5).all()
    steps = torch.stack(legs).diff(dim=0)
    assert steps.abs().max() <= 1  # one route point after the other
    assert (steps != 0).sum() >= 24  # they reach their goals and go on
    assert (crowd.direction == 1).any() and (crowd.direction == -1).any()


def test_free_routes_off_the_corridor_setting():
    env = gdrl.GuideDogEnv(
        batch_size=[2],
        pool_size=2,
        scenario="corridor",
        pedestrians={"count": 2, "routes": "free"},
        lidar={"compile": False},
    )
    assert env.crowd.route is None
    with pytest.raises(ValueError, match="env.pedestrians.routes"):
        gdrl.GuideDogEnv(batch_size=[2], pool_size=2, pedestrians={"count": 2, "routes": "lanes"})
