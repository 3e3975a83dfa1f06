"""Floor plans: the plan's walls, doors and rooms in whole cells, furniture off the doors, the
building's size, episodes from room to room, difficulty in closed form, map directories, and
the lattice oracle's replacement of infeasible draws."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch
from scipy import ndimage

import gdrl.baselines.feasibility as feasibility
from gdrl import GuideDogEnv
from gdrl.baselines.lattice import Plan
from gdrl.baselines.lattice_policy import _merged
from gdrl.evaluation import by_difficulty, run_episodes
from gdrl.sim.grid import GridStack
from gdrl.sim.robot import GuidePair, RobotConfig
from gdrl.world import difficulty
from gdrl.world.buildings import FloorplanConfig, building_episode, floorplan_map
from gdrl.world.buildings.doors import DOOR
from gdrl.world.buildings.furniture import furnish
from gdrl.world.buildings.layout import _Cells, draw_plan
from gdrl.world.episodes import MapEpisodes
from gdrl.world.planning import GridPlanner
from gdrl.world.pool import cat_pools
from gdrl.world.ros_map import MapFileError
from gdrl.world.scenarios import ScenarioError, build_pool
from tests.conftest import room_image, write_ros_map

PAIR = GuidePair(RobotConfig(), spacing=0.1)
RES = 0.2


def _plan(seed, **overrides):
    cfg = dataclasses.replace(FloorplanConfig(), **overrides)
    return draw_plan(np.random.default_rng(seed), 100, 90, RES, cfg), cfg


@pytest.mark.parametrize("width, cells", [(0.85, 5), (1.0, 5), (1.2, 6)])
def test_doors_are_their_width_in_whole_cells_rounded_up_and_a_wall_thick(width, cells):
    for seed in range(5):
        plan, _ = _plan(seed, door_width=(width, width))
        assert plan.doors
        for u0, u1, v0, v1 in plan.doors:
            assert sorted((u1 - u0, v1 - v0)) == sorted((cells, 1))  # wall 0.2 m: one cell


def test_every_room_is_reached_even_without_corridor_doors():
    for seed in range(8):
        plan, _ = _plan(seed, corridor_door=0.0, connecting_door=0.0)
        free = plan.label != -1
        parts, _ = ndimage.label(free)  # 4-connected: through doors, not round wall corners
        corridor = np.unique(parts[plan.label == 0])
        assert len(corridor) == 1
        for k in range(1, len(plan.rooms) + 1):
            assert np.all(parts[plan.label == k] == corridor[0]), (seed, k)


def test_rooms_are_walled_off_but_for_their_doors():
    plan, _ = _plan(3)
    doors = plan.label == DOOR
    for k, (u0, u1, v0, v1) in enumerate(plan.rooms, start=1):
        ring = np.zeros_like(doors)
        ring[max(v0 - 1, 0) : v1 + 1, max(u0 - 1, 0) : u1 + 1] = True
        ring[v0:v1, u0:u1] = False
        assert np.all((plan.label[ring] == -1) | doors[ring]), k


def test_furniture_stays_in_its_room_and_off_the_doors():
    plan, cfg = _plan(4, furniture=(3, 3), door_clearance=1.2, hall=0.0)
    taken = furnish(np.random.default_rng(0), plan, _Cells(RES, cfg), cfg)
    assert taken.sum() > 0
    assert not np.any(taken & plan.keep_free)
    assert np.all(plan.label[taken] > 0)


def test_the_building_is_its_drawn_size_inside_its_outer_walls():
    cfg = dataclasses.replace(FloorplanConfig(), size=(16.0, 16.0))
    for seed in range(4):
        b = floorplan_map(np.random.default_rng(seed), (100, 100), RES, cfg)
        rows, cols = np.nonzero(~b.grid)
        # 80 cells a side, one cell of outer wall each end: 78 free cells across, both ways
        assert (rows.max() - rows.min() + 1, cols.max() - cols.min() + 1) == (78, 78)
    plan, _ = _plan(0)
    main = np.flatnonzero((plan.label[:, 1:-1] == 0).all(axis=1))  # the main corridor
    assert len(main) and (plan.label[main, 0] == -1).all()  # from outer wall to outer wall


def test_a_building_too_large_for_the_map_is_an_error_naming_the_key():
    cfg = dataclasses.replace(FloorplanConfig(), size=(30.0, 40.0))
    with pytest.raises(ValueError, match="env.floorplan.size"):
        floorplan_map(np.random.default_rng(0), (100, 100), RES, cfg)


@pytest.mark.parametrize(
    "override, key",
    [
        (dict(hall=1.5), "env.floorplan.hall"),
        (dict(door_width=(1.2, 0.9)), "env.floorplan.door_width"),
        (dict(size=(8.0, 40.0)), "env.floorplan.size"),
        (dict(wall=-0.1), "env.floorplan.wall"),
    ],
)
def test_bad_floorplan_settings_name_their_key(override, key):
    with pytest.raises(ValueError, match=key):
        dataclasses.replace(FloorplanConfig(), **override).validate()


@pytest.mark.parametrize("route", [(12.0, 14.0), (2.0, 6.0)])
def test_episodes_go_from_a_room_to_another_their_route_length_away(route):
    cfg = dataclasses.replace(FloorplanConfig(), route_length=route)
    rng = np.random.default_rng(2)
    found = 0
    for _ in range(6):
        building = floorplan_map(rng, (100, 100), RES, cfg)
        grids = GridStack.from_numpy(building.grid, resolution=RES)
        on_map = MapEpisodes(building.grid, grids, PAIR)
        episode = building_episode(on_map, building, rng, cfg)
        if episode is None:
            continue
        found += 1
        geodesic = GridPlanner(
            building.grid,
            grids.distance[0].numpy(),
            resolution=RES,
            lethal_radius=PAIR.robot.width / 2,
            inflation_cost=0.0,
        )
        start, goal = geodesic.cell_of(episode.start[:2]), geodesic.cell_of(episode.goal)
        assert 0 < building.rooms[start] != building.rooms[goal] > 0
        dist, _ = geodesic.distances_from(start)
        assert route[0] - 1e-6 <= dist[goal] <= route[1] + 1e-6
    assert found >= 4


def test_steady_turn_limit_is_where_the_hitch_angle_settles_at_the_jackknife_limit():
    robot = RobotConfig()
    limit = difficulty.steady_turn_limit(robot)
    assert robot.steady_hitch_angle(limit) == pytest.approx(robot.max_hitch_angle, abs=1e-9)
    assert robot.steady_hitch_angle(0.95 * limit) > robot.max_hitch_angle


def _arc(radius, start=(-3.0, 0.0), after=4.0):
    t = np.linspace(0, np.pi / 2, 200)
    arc = np.c_[radius * np.sin(t), radius - radius * np.cos(t)]
    return np.r_[[start], arc, [[radius, radius + after]]]


def test_sharp_turns_in_closed_form():
    limit = difficulty.steady_turn_limit(RobotConfig())  # 1.62 m
    assert difficulty.sharp_turns(np.array([[0.0, 0.0], [10.0, 0.0]]), limit) == 0
    assert difficulty.sharp_turns(np.array([[0.0, 0], [5, 0], [5, 5]]), limit) == 1
    assert difficulty.sharp_turns(np.array([[0.0, 0], [5, 0], [5, 5], [10, 5]]), limit) == 2
    assert difficulty.sharp_turns(_arc(3.0), limit) == 0  # wider than the steady circle
    assert difficulty.sharp_turns(_arc(0.8), limit) == 1  # tighter
    stairs = np.cumsum(np.c_[np.full(40, 0.2), np.tile([0.0, 0.2], 20)], axis=0)
    assert difficulty.sharp_turns(stairs, limit) == 0  # a grid path's diagonal
    assert [difficulty.level(t) for t in (0, 3, 4, 5, 6, 9)] == [0, 0, 1, 1, 2, 2]


@pytest.mark.parametrize("door, width", [(5, 1.0), (7, 1.4)])
def test_narrowest_is_a_doors_clear_width(door, width):
    grid = np.ones((30, 30), dtype=bool)
    grid[5:25, 5:25] = False  # a room 4 m across
    grid[14, :] = True
    grid[14, 12 - door // 2 : 13 + door // 2] = False  # a wall across it, a door round column 12
    distance = GridStack.from_numpy(grid, resolution=RES).distance[0].numpy()
    y = np.arange(2.0, 4.01, 0.1)  # through the door's middle column, well clear of the walls
    path = np.c_[np.full_like(y, 2.5), y]
    assert difficulty.narrowest(path, distance, RES, (0.0, 0.0)) == pytest.approx(width, abs=1e-6)


def _two_maps(tmp_path, second_resolution=0.1):
    small = room_image(60, 80)
    write_ros_map(tmp_path, room_image(), resolution=0.1, name="a", origin=(-5.0, 2.0, 0.0))
    write_ros_map(tmp_path, small, resolution=second_resolution, name="b")
    return tmp_path


def test_a_map_directory_pads_the_maps_to_one_origin_and_shares_the_episodes(tmp_path):
    pool = build_pool("map", pair=PAIR, pool_size=6, seed=0, map_file=str(_two_maps(tmp_path)))
    assert pool.grids.occupied.shape == (2, 120, 160) and pool.grids.origin == (0.0, 0.0)
    assert pool.map_index.tolist() == [0, 0, 0, 1, 1, 1]
    assert pool.grids.occupied[1, 60:, :].all() and pool.grids.occupied[1, :, 80:].all()
    on_small = pool.start[pool.map_index == 1, :2]
    assert (on_small[:, 0] < 8.0).all() and (on_small[:, 1] < 6.0).all()


def test_map_directories_refuse_mixed_resolutions_empty_dirs_and_fixed_starts(tmp_path):
    with pytest.raises(MapFileError, match=r"b\.yaml: resolution 0\.05"):
        build_pool("map", pair=PAIR, pool_size=2, seed=0, map_file=str(_two_maps(tmp_path, 0.05)))
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(MapFileError, match="holds no"):
        build_pool("map", pair=PAIR, pool_size=2, seed=0, map_file=str(empty))
    with pytest.raises(ScenarioError, match="holds 2 maps"):
        build_pool(
            "map", pair=PAIR, pool_size=2, seed=0, map_file=str(tmp_path), start=[1.0, 1.0, 0.0]
        )


def test_take_and_cat_keep_episodes_with_their_maps():
    a = build_pool("random", pair=PAIR, pool_size=3, seed=0)
    b = build_pool("corridor", pair=PAIR, pool_size=2, seed=1)
    both = cat_pools([a, b])
    assert both.scenario == ["random"] * 3 + ["corridor"] * 2
    picked = both.take(torch.tensor([4, 0]))
    assert picked.grids.occupied.shape[0] == 2  # only the maps the episodes use
    assert torch.equal(picked.grids.occupied[picked.map_index[0]], b.grids.occupied[1])
    assert torch.equal(picked.start, torch.stack((b.start[1], a.start[0])))
    assert picked.targets.shape[1] == max(a.targets.shape[1], b.targets.shape[1])
    assert picked.sharp_turns.tolist() == [b.sharp_turns[1].item(), a.sharp_turns[0].item()]
    assert picked.scenario == ["corridor", "random"]
    assert np.array_equal(picked.paths[0], b.paths[1]) and np.array_equal(
        picked.paths[1], a.paths[0]
    )
    assert picked.walkways.shape[0] == 2 and picked.num_walkways.tolist() == [0, 0]


def test_a_retried_plan_replaces_only_its_rows():
    def plan(b, t, value):
        return Plan(
            torch.full((b, t), value),
            torch.full((b, t + 1, 4), float(value)),
            torch.full((b,), t),
            torch.zeros(b, dtype=torch.bool),
            torch.zeros(b, dtype=torch.bool),
            torch.ones(b, dtype=torch.long),
            1.0,
        )

    second = plan(1, 5, 2)
    second.found[:] = True
    merged = _merged(plan(3, 2, 1), second, torch.tensor([1]))
    assert merged.actions.tolist() == [[1, 1, -1, -1, -1], [2] * 5, [1, 1, -1, -1, -1]]
    assert merged.states.shape == (3, 6, 4) and (merged.states[0, 2:] == 1).all()
    assert merged.found.tolist() == [False, True, False] and merged.length.tolist() == [2, 5, 2]
    assert merged.expansions.tolist() == [1, 2, 1] and merged.seconds == 2.0


def _fake_oracle(monkeypatch, ok):
    """The lattice replaced by a rule: an episode is feasible when ``ok(goal)``."""

    def plan_found(env, pool):
        found = torch.tensor([bool(ok(g)) for g in pool.goal.tolist()])
        return found, torch.zeros_like(found)

    monkeypatch.setattr(feasibility, "plan_found", plan_found)


def test_infeasible_draws_are_replaced_in_place_by_feasible_ones(monkeypatch):
    plain = GuideDogEnv(batch_size=[2], scenario="random", pool_size=12, seed=3, feasibility="none")
    _fake_oracle(monkeypatch, lambda g: g[0] < 10.0)
    env = GuideDogEnv(batch_size=[2], scenario="random", pool_size=12, seed=3, feasibility="all")
    kept = plain.pool.goal[:, 0] < 10.0
    assert 0 < kept.sum() < 12  # some draws were rejected
    assert env.pool.num_episodes == 12 and (env.pool.goal[:, 0] < 10.0).all()
    assert torch.equal(env.pool.goal[kept], plain.pool.goal[kept])  # the others stay in place
    report = env.feasibility
    assert report.rejected >= int((~kept).sum()) and report.checked > 12
    td = env.reset()  # the env runs on its new pool
    assert td["observation"].isfinite().all()


def test_auto_checks_floorplans_only_and_a_never_feasible_scenario_is_an_error(monkeypatch):
    _fake_oracle(monkeypatch, lambda g: False)
    env = GuideDogEnv(batch_size=[2], scenario="random", pool_size=4, seed=0)  # auto
    assert env.feasibility is None
    with pytest.raises(ScenarioError, match="env.feasibility"):
        GuideDogEnv(batch_size=[2], scenario="random", pool_size=4, seed=0, feasibility="all")


def test_floorplan_pools_are_checked_and_keep_their_size():
    env = GuideDogEnv(batch_size=[2], scenario="floorplan", pool_size=4, seed=5)
    report = env.feasibility
    assert report.checked >= 4 and 0 <= report.rejected_share < 1
    assert report.exhausted <= report.rejected
    assert env.pool.num_episodes == 4 and math.isfinite(report.seconds)


def _idle(td):
    td.set("action", torch.ones(td.batch_size, dtype=torch.long))  # IDLE
    return td


def test_evaluation_rows_carry_each_episodes_scenario_and_difficulty():
    env = GuideDogEnv(batch_size=[6], scenario="mixed", pool_size=6, seed=0, feasibility="none")
    results = run_episodes(env, _idle, max_steps=4)
    pool = env.pool
    assert [r.scenario for r in results] == pool.scenario
    assert [r.difficulty for r in results] == pool.difficulty.tolist()
    assert [r.sharp_turns for r in results] == pool.sharp_turns.tolist()
    levels = by_difficulty(results)
    assert sum(row["episodes"] for row in levels.values()) == 6
    assert set(levels) <= set(difficulty.LEVELS)


def test_without_an_oracle_a_checked_pool_is_an_error_naming_the_key(monkeypatch):
    monkeypatch.setattr("gdrl.envs.pools.FEASIBILITY_ORACLES", {})
    with pytest.raises(RuntimeError, match="env.feasibility=all: no feasibility oracle"):
        GuideDogEnv(batch_size=[1], scenario="random", pool_size=2, seed=0, feasibility="all")
    GuideDogEnv(batch_size=[1], scenario="random", pool_size=2, seed=0, feasibility="none")
