"""ROS maps, scenarios, planning and local targets."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from gdrl.sim.grid import GridStack, distance_to_obstacles
from gdrl.sim.robot import GuidePair, RobotConfig
from gdrl.world.episodes import MapEpisodes
from gdrl.world.planning import GridPlanner, NoPathError, local_targets
from gdrl.world.ros_map import MapFileError, load_ros_map
from gdrl.world.scenarios import ScenarioError, build_pool, mixture_counts
from tests.conftest import room_image as room
from tests.conftest import write_ros_map

PAIR = GuidePair(RobotConfig(), spacing=0.1)


def test_ros_map_resolution_origin_and_row_flip(tmp_path):
    path = write_ros_map(tmp_path, room(), resolution=0.05, origin=(-2.0, -3.0, 0.0))
    ros = load_ros_map(path)
    assert ros.resolution == 0.05 and ros.origin == (-2.0, -3.0)
    assert ros.occupied.shape == (120, 160)
    # image rows 10:30 from the top are grid rows 90:110 from the bottom
    assert ros.occupied[95, 25] and not ros.occupied[15, 25]


def test_ros_map_negate_thresholds_unknown_and_png(tmp_path):
    pixels = np.array([[0, 100, 205, 254]] * 4, dtype=np.uint8)  # p = 1.0, 0.61, 0.196, 0.004
    from PIL import Image

    Image.fromarray(pixels, mode="L").save(tmp_path / "m.png")
    (tmp_path / "m.yaml").write_text(
        "image: m.png\nresolution: 0.1\norigin: [0, 0, 0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    occ = load_ros_map(tmp_path / "m.yaml").occupied[0]
    assert occ.tolist() == [True, True, True, False]  # 0.61 and 0.196 are unknown: blocked
    (tmp_path / "n.yaml").write_text(
        "image: m.png\nresolution: 0.1\norigin: [0, 0, 0]\nnegate: 1\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    occ = load_ros_map(tmp_path / "n.yaml").occupied[0]
    assert occ.tolist() == [False, True, True, True]


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d.unlink(), "does not exist"),
        (
            lambda d: d.write_text("image: map.pgm\nresolution: 0\norigin: [0, 0, 0]\n"),
            "resolution",
        ),
        (
            lambda d: d.write_text("image: map.pgm\nresolution: fine\norigin: [0, 0, 0]\n"),
            "resolution",
        ),
        (lambda d: d.write_text("resolution: 0.1\norigin: [0, 0, 0]\n"), "image"),
        (
            lambda d: d.write_text("image: nope.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n"),
            "nope.pgm",
        ),
        (lambda d: d.write_text("image: map.pgm\nresolution: 0.1\norigin: [0, 0]\n"), "origin"),
        (
            lambda d: d.write_text(
                "image: map.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nmode: fancy\n"
            ),
            "mode",
        ),
        (lambda d: d.write_text("image: [unclosed\n"), "YAML"),
    ],
)
def test_malformed_map_files_name_the_file(tmp_path, mutate, message):
    path = write_ros_map(tmp_path, room())
    from pathlib import Path

    mutate(Path(path))
    with pytest.raises(MapFileError, match=message):
        load_ros_map(path)


def test_truncated_image_is_an_error_naming_it(tmp_path):
    path = write_ros_map(tmp_path, room())
    image = tmp_path / "map.pgm"
    image.write_bytes(image.read_bytes()[:-5000])
    with pytest.raises(MapFileError, match="map.pgm"):
        load_ros_map(path)


def test_planner_path_avoids_obstacles_and_prefers_clearance():
    grid = np.zeros((50, 50), dtype=bool)
    grid[:, 25] = True
    grid[40:, 25] = False  # a gap near the top
    planner = GridPlanner(
        grid, distance_to_obstacles(grid, 0.2), resolution=0.2, lethal_radius=0.25
    )
    path = planner.path(np.array([1.0, 1.0]), np.array([9.0, 1.0]))
    cells = np.floor(path / 0.2).astype(int)
    assert not grid[cells[:, 1], cells[:, 0]].any()
    assert path[:, 1].max() >= 8.0  # it goes through the gap
    # and it keeps the robot's half width (0.25 m) from every obstacle: no squeezing past
    d = distance_to_obstacles(grid, 0.2)[cells[1:-1, 1], cells[1:-1, 0]]
    assert d.min() >= 0.25
    assert np.allclose(path[0], [1.0, 1.0]) and np.allclose(path[-1], [9.0, 1.0])


def test_planner_refuses_gaps_narrower_than_the_robot():
    grid = np.zeros((50, 50), dtype=bool)
    grid[:, 25] = True
    grid[30:32, 25] = False  # a 0.4 m gap: the 0.5 m wide robot does not fit
    planner = GridPlanner(
        grid, distance_to_obstacles(grid, 0.2), resolution=0.2, lethal_radius=0.25
    )
    with pytest.raises(NoPathError):
        planner.path(np.array([1.0, 1.0]), np.array([9.0, 1.0]))


def test_local_targets_spacing_and_goal_last():
    path = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 5.0]])
    targets = local_targets(path, 2.0)
    assert np.allclose(targets[-1], [10.0, 5.0])
    gaps = np.linalg.norm(np.diff(np.vstack(([0.0, 0.0], targets)), axis=0), axis=1)
    assert np.allclose(gaps[:5], 2.0)
    with pytest.raises(ValueError, match="target_spacing"):
        local_targets(path, 0.0)


@pytest.mark.parametrize("scenario", ["random", "corridor"])
def test_pools_start_collision_free_and_goals_clear(scenario):
    pool = build_pool(scenario, pair=PAIR, pool_size=12, seed=3)
    state = PAIR.straight_state(pool.start)
    maps = pool.map_index
    robot, follower = PAIR.collisions(pool.grids, maps, state)
    assert not robot.any() and not follower.any()
    assert not pool.grids.is_occupied(maps, pool.goal.unsqueeze(1)).any()
    last = pool.targets[torch.arange(pool.num_episodes), pool.num_targets - 1]
    assert torch.allclose(last, pool.goal)
    for path, m in zip(
        pool.paths, maps.tolist(), strict=True
    ):  # the global path crosses no obstacle
        pts = torch.as_tensor(path, dtype=torch.float32).unsqueeze(0)
        assert not pool.grids.is_occupied(torch.tensor([m]), pts).any()


def _walled_room(start_clearance):
    """10 m x 10 m at 0.1 m: a wall along x in [5.0, 5.1), y < 6 m, and a thin one along
    y in [7.0, 7.1), x < 4 m."""
    occupied = np.zeros((100, 100), dtype=bool)
    occupied[[0, -1], :] = occupied[:, [0, -1]] = True
    occupied[:60, 50] = True
    occupied[70, :40] = True
    grids = GridStack.from_numpy(occupied, resolution=0.1, safety_margin=0.3)
    return MapEpisodes(occupied, grids, PAIR, start_clearance)


def test_margin_starts_keep_robot_cane_and_follower_out_of_the_inflated_zone():
    poses = np.array(
        [
            [7.5, 3.5, np.pi / 2],  # 2.15 m from the long wall: clear under both rules
            [5.5, 3.5, np.pi / 2],  # the robot's side 0.15 m from the long wall (margin 0.3 m)
            [2.0, 7.8, np.pi / 2],  # robot and follower free, the cane across the thin wall
        ]
    )
    assert _walled_room("contact").start_is_clear(poses).tolist() == [True, True, True]
    assert _walled_room("margin").start_is_clear(poses).tolist() == [True, False, False]
    assert _walled_room("margin").could_start_at(poses[2, :2])  # facing another way it is clear


@pytest.mark.parametrize("scenario", ["random", "corridor"])
def test_drawn_pools_start_outside_the_inflated_zone(scenario):
    pool = build_pool(scenario, pair=PAIR, pool_size=12, seed=3)
    cane = GuidePair(RobotConfig(), spacing=0.1, collide_cane=True)
    state = cane.straight_state(pool.start)
    robot, follower = cane.collisions(pool.grids, pool.map_index, state, inflated=True)
    assert not robot.any() and not follower.any()


def test_a_mixed_pool_holds_each_scenario_in_its_share():
    pool = build_pool(
        "mixed", pair=PAIR, pool_size=10, seed=5, mixture={"random": 3.0, "corridor": 1.0}
    )
    assert pool.num_episodes == 10 and pool.grids.occupied.shape[0] == 10
    assert pool.map_index.tolist() == list(range(10))
    # a corridor map is mostly wall, a random map mostly free: 2 corridors first (sorted names)
    solid = pool.grids.occupied.float().mean(dim=(1, 2))
    assert (solid[:2] > 0.5).all() and (solid[2:] < 0.5).all()
    assert mixture_counts(None, 256) == {"corridor": 128, "random": 128}
    for bad, message in (({"maze": 1.0}, "mixes"), ({"random": 0.0}, "> 0"), ({}, "mixes")):
        with pytest.raises(ScenarioError, match=message):
            mixture_counts(bad, 8)
    with pytest.raises(ScenarioError, match="too small"):
        mixture_counts({"random": 1.0, "corridor": 1.0}, 1)


def test_start_clearance_must_be_known():
    with pytest.raises(ScenarioError, match="start_clearance"):
        build_pool("random", pair=PAIR, pool_size=2, seed=0, start_clearance="loose")


def test_same_seed_same_pool_other_seed_other_maps():
    a = build_pool("random", pair=PAIR, pool_size=4, seed=7)
    b = build_pool("random", pair=PAIR, pool_size=4, seed=7)
    c = build_pool("random", pair=PAIR, pool_size=4, seed=8)
    assert torch.equal(a.grids.occupied, b.grids.occupied) and torch.equal(a.start, b.start)
    assert not torch.equal(a.grids.occupied, c.grids.occupied)


def test_map_scenario_fixed_start_and_goal(tmp_path):
    path = write_ros_map(tmp_path, room(), resolution=0.1)
    pool = build_pool(
        "map",
        pair=PAIR,
        pool_size=8,
        seed=0,
        map_file=path,
        start=[3.0, 2.0, 0.0],
        goal=[13.0, 9.0],
    )
    assert pool.num_episodes == 1
    assert pool.start[0].tolist() == pytest.approx([3.0, 2.0, 0.0])
    assert pool.goal[0].tolist() == pytest.approx([13.0, 9.0])
    random_goals = build_pool(
        "map", pair=PAIR, pool_size=5, seed=0, map_file=path, start=[3.0, 2.0, 0.0]
    )
    assert random_goals.num_episodes == 5 and torch.allclose(
        random_goals.start[:, :2], torch.tensor([3.0, 2.0])
    )


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(start=[2.5, 9.0, 0.0], goal=[13.0, 9.0]), "env.start"),  # inside the pillar
        (dict(start=[0.9, 2.0, 0.0], goal=[13.0, 9.0]), "env.start"),  # follower behind in the wall
        (dict(start=[3.0, 2.0, 0.0], goal=[3.0, 10.0]), "env.goal"),  # inside the pillar
        (dict(start=[3.0, 2.0, 0.0], goal=[30.0, 9.0]), "env.goal"),  # off the map
        (dict(start=[3.0, 2.0]), "env.start"),  # not [x, y, yaw]
    ],
)
def test_fixed_start_or_goal_inside_obstacles_are_refused(tmp_path, kwargs, message):
    path = write_ros_map(tmp_path, room(), resolution=0.1)
    with pytest.raises(ScenarioError, match=message):
        build_pool("map", pair=PAIR, pool_size=2, seed=0, map_file=path, **kwargs)


def test_map_with_no_free_start_is_refused(tmp_path):
    full = np.ones((40, 40), dtype=bool)
    full[18:22, 18:22] = False  # a 0.4 m hole: no room for robot and follower
    path = write_ros_map(tmp_path, full, resolution=0.1)
    with pytest.raises(ScenarioError, match="no start pose"):
        build_pool("map", pair=PAIR, pool_size=2, seed=0, map_file=path)


def test_scenario_settings_errors(tmp_path):
    with pytest.raises(ScenarioError, match="unknown scenario 'maze'"):
        build_pool("maze", pair=PAIR, pool_size=2, seed=0)
    with pytest.raises(ScenarioError, match="env.map_file"):
        build_pool("map", pair=PAIR, pool_size=2, seed=0)
    with pytest.raises(ScenarioError, match="scenario=map only"):
        build_pool("random", pair=PAIR, pool_size=2, seed=0, start=[1.0, 1.0, 0.0])
    with pytest.raises(ScenarioError, match="pool_size"):
        build_pool("random", pair=PAIR, pool_size=0, seed=0)


def test_a_map_is_sized_before_it_is_parsed_or_decoded(tmp_path, monkeypatch):
    """A map from someone else: a YAML over its limit is not parsed, an image over its pixel
    limit is refused from its header, before it is decoded."""
    import gdrl.world.ros_map as ros_map

    path = write_ros_map(tmp_path, room())
    monkeypatch.setattr(ros_map, "MAX_MAP_PIXELS", 100)
    decoded = []
    monkeypatch.setattr(ros_map.Image.Image, "load", lambda self: decoded.append(self))
    with pytest.raises(MapFileError, match=r"map.pgm: \d+ x \d+ pixels, more than a map's 100"):
        load_ros_map(path)
    assert not decoded
    monkeypatch.setattr(ros_map, "MAX_YAML_BYTES", 10)
    parsed = []
    monkeypatch.setattr(ros_map.yaml, "safe_load", lambda text: parsed.append(text))
    with pytest.raises(MapFileError, match="larger than a map YAML's 10 bytes"):
        load_ros_map(path)
    assert not parsed
