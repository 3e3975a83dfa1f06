"""Passages where a guide meets people (gdrl.world.passages) and the exact wall gaps people keep
(gdrl.sim.people.walls): known answers on hand-made grids, a person through a 0.8 m door, the
junction and doorway maps and their walkways, and the people of ``layout=walkway``."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

import gdrl
from gdrl.sim.grid import GridStack
from gdrl.sim.people.walls import WINDOW, wall_gaps
from gdrl.world.passages import DoorwayConfig, JunctionConfig, doorway_map, junction_map
from tests.conftest import composed


def _normal(grids):
    from gdrl.envs.crowd import _wall_normals

    return _wall_normals(grids)


# ------------------------------------------------------------------------------- wall gaps
def test_wall_gaps_are_exact_at_a_face_a_corner_inside_and_beyond_the_window():
    """A wall filling x >= 2.0 m (0.2 m cells): 0.5 m from (1.5, 1.0), facing -x; 0 inside it.
    A lone cell [1.0, 1.2] x [1.0, 1.2]: from (0.7, 0.6) its corner is 0.5 m away (3-4-5),
    along (-0.6, -0.8). The map's edge counts as a wall: (1.0, 0.1) is 0.1 m from it. Nothing
    within the window: at least WINDOW cells, whatever the clearance says."""
    occupied = np.zeros((20, 20), dtype=bool)
    occupied[:, 10:] = True
    grids = GridStack.from_numpy(occupied, resolution=0.2)
    points = torch.tensor([[[1.5, 1.0], [2.1, 1.0], [1.0, 0.1]]])
    gap, away = wall_gaps(grids, torch.tensor([0]), points, _normal(grids))
    torch.testing.assert_close(gap, torch.tensor([[0.5, 0.0, 0.1]]))
    torch.testing.assert_close(away[0, [0, 2]], torch.tensor([[-1.0, 0.0], [0.0, 1.0]]))
    lone = np.zeros((40, 40), dtype=bool)
    lone[5, 5] = True
    grids = GridStack.from_numpy(lone, resolution=0.2)
    points = torch.tensor([[[0.7, 0.6], [4.0, 4.0]]])
    gap, away = wall_gaps(grids, torch.tensor([0]), points, _normal(grids))
    assert gap[0, 0].item() == pytest.approx(0.5, abs=1e-5)
    torch.testing.assert_close(away[0, 0], torch.tensor([-0.6, -0.8]))
    assert gap[0, 1].item() >= WINDOW * 0.2 - 1e-6


def test_the_wall_gap_kernel_agrees_with_the_tensor_code():
    """numba's ``wall_gap`` against :func:`wall_gaps`, 500 points on a random grid with an
    offset origin: gaps and directions to 1e-6."""
    from gdrl.sim import kernels
    from gdrl.sim.kernels import walk_fields

    if not kernels.available("cpu"):
        pytest.skip("numba is not available")
    from gdrl.sim.kernels.walls import wall_gap

    occupied = np.random.default_rng(0).random((30, 40)) < 0.15
    grids = GridStack.from_numpy(occupied, resolution=0.2, origin=(-1.0, 2.0))
    normal = _normal(grids)
    fields = walk_fields(grids, normal).numpy()
    points = torch.rand(1, 500, 2, generator=torch.Generator().manual_seed(0))
    points = points * torch.tensor([8.0, 6.0]) + torch.tensor([-1.0, 2.0])
    gap, away = wall_gaps(grids, torch.tensor([0]), points, normal)
    origin = np.array([-1.0, 2.0, 0.2], dtype=np.float32)
    got = np.array([wall_gap(np.float32(x), np.float32(y), 0, 40, 30, origin, fields)
                    for x, y in points[0].numpy()])  # fmt: skip
    np.testing.assert_allclose(got[:, 0], gap[0].numpy(), atol=1e-6)
    np.testing.assert_allclose(got[:, 1:], away[0].numpy(), atol=1e-6)


@pytest.mark.parametrize("kernel", [False, True])
def test_an_orca_person_walks_through_a_door_a_third_wider_than_them(kernel):
    """A wall at y = 3.0-3.2 m with a door 0.8 m clear (cells x = 1.6-2.4 m): a person 0.6 m
    across, at 1 m/s from (2.0, 1.0) to (2.0, 5.0), walks through within 10 s without ever
    entering the wall (its exact gap >= its radius)."""
    import functools

    from gdrl.envs.crowd import _lookup
    from gdrl.sim import kernels
    from gdrl.sim.crowd import PedestrianConfig
    from gdrl.sim.people import orca_integrate

    if kernel and not kernels.available("cpu"):
        pytest.skip("numba is not available")
    occupied = np.zeros((30, 20), dtype=bool)
    occupied[15, :] = True
    occupied[15, 8:12] = False
    grids = GridStack.from_numpy(occupied, resolution=0.2)
    normal, cfg = _normal(grids), PedestrianConfig(count=1, model="orca")
    position, velocity = torch.tensor([[[2.0, 1.0]]]), torch.zeros(1, 1, 2)
    goal, speed, radius = torch.tensor([[[2.0, 5.0]]]), torch.ones(1, 1), torch.full((1, 1), 0.3)
    walk = functools.partial(
        kernels.orca_walk if kernel else orca_integrate, cfg=cfg, grids=grids, normal=normal
    )
    if not kernel:
        walk = functools.partial(walk, lookup=functools.partial(_lookup, grids))
    index = torch.tensor([0])
    for _ in range(20):  # 10 s of 0.5 s steps
        position, velocity = walk(position, velocity, goal, speed, radius, index, None, 0.5)
        assert wall_gaps(grids, index, position)[0].item() >= 0.3 - 1e-5
    assert position[0, 0, 1].item() > 4.0


# ---------------------------------------------------------------------------------- passages
def _cells(grid, points, resolution=0.2):
    """The occupancy of the cells holding ``points`` ``(M, 2)``."""
    col = np.floor(points[:, 0] / resolution).astype(int)
    row = np.floor(points[:, 1] / resolution).astype(int)
    return grid[row, col]


def _along(segment, count=200, short=0.0):
    """Points along ``segment``, ``short`` [m] short of either end."""
    a, b = segment
    length = np.linalg.norm(b - a)
    t = np.linspace(short / length, 1 - short / length, count)
    return a + t[:, None] * (b - a)


@pytest.mark.parametrize("crossing", ["T", "X"])
def test_a_junction_holds_the_pairs_turn_and_walkways_through_the_crossing(crossing):
    """The route (an arm, the crossing's centre, a second arm at right angles) and each walkway
    are free their whole length and by half the width each side; a T has one walkway, an X
    two; both cross the route's corner (the crossing's centre)."""
    rng = np.random.default_rng(0)
    for _ in range(10):
        p = junction_map(rng, (100, 100), 0.2, JunctionConfig(crossing=crossing))
        first, second = p.line[1] - p.line[0], p.line[2] - p.line[1]
        assert abs(float(first @ second)) < 1e-9  # a right-angle turn
        assert len(p.walkways) == (1 if crossing == "T" else 2)
        for segment in (p.line[:2], p.line[1:], *p.walkways):
            assert not _cells(p.grid, _along(segment)).any()
            direction = (segment[1] - segment[0]) / np.linalg.norm(segment[1] - segment[0])
            aside = np.array([-direction[1], direction[0]]) * (p.width / 2 - 0.25)
            assert not _cells(p.grid, _along(segment) + aside).any()
            assert not _cells(p.grid, _along(segment) - aside).any()
        for a, b in p.walkways:  # through the crossing: the centre lies on the segment
            t = np.clip((p.line[1] - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
            assert np.linalg.norm(a + t * (b - a) - p.line[1]) < 1e-9


def test_a_doorway_has_walls_between_corridor_and_rooms_and_free_doors():
    """Each door's walkway runs free from inside its room across the corridor; the wall beside
    the door, 0.1 m past the door's half-width plus a cell, is occupied (a wall, not an open
    side); the route runs free along the corridor's centre line."""
    rng = np.random.default_rng(1)
    cfg = DoorwayConfig()
    for _ in range(10):
        p = doorway_map(rng, (100, 100), 0.2, cfg)
        assert not _cells(p.grid, _along(p.line, short=0.2)).any()  # ends on a cell's edge
        along = (p.line[1] - p.line[0]) / np.linalg.norm(p.line[1] - p.line[0])
        assert 1 <= len(p.walkways) <= cfg.doors[1]
        for segment in p.walkways:
            assert not _cells(p.grid, _along(segment)).any()
            # where the walkway meets the corridor's wall, a wall on either side of the door
            inward = segment[0] - segment[1]
            inward /= np.linalg.norm(inward)
            centre = segment[1] + inward * (p.width - 0.5)
            wall = centre + inward * 0.1  # inside the wall's band
            beside = cfg.door_width[1] / 2 + 0.2 + 0.1
            assert _cells(p.grid, np.stack((wall + along * beside, wall - along * beside))).all()


def test_bad_passage_settings_name_their_key():
    with pytest.raises(ValueError, match="env.junction.crossing"):
        JunctionConfig(crossing="Y").validate()
    with pytest.raises(ValueError, match="env.doorway.door_width"):
        DoorwayConfig(door_width=(1.2, 0.8)).validate()
    with pytest.raises(ValueError, match="do not fit"):
        junction_map(np.random.default_rng(0), (40, 40), 0.2, JunctionConfig())


# ------------------------------------------------------------------------------ walkway people
def test_walkway_people_start_on_a_walkway_and_walk_to_its_ends():
    """``env/crowd=junction``: every person starts on one of its map's walkways, heads for one
    end and has the other as home; on arrival the two swap."""
    cfg = composed("env/crowd=junction", config_name="evaluate")
    env = gdrl.make_env(cfg.env, batch_size=[16], pool_size=16, lidar={"compile": False})
    env.reset()
    crowd = env.crowd
    ways = env.pool.walkways[env._episode]  # (B, W, 2, 2)
    number = env.pool.num_walkways[env._episode]
    a, b = ways[:, None, :, 0], ways[:, None, :, 1]  # (B, 1, W, 2)
    p = crowd.position[:, :, None]
    t = (((p - a) * (b - a)).sum(-1) / ((b - a) ** 2).sum(-1)).clamp(0, 1)
    off = (a + t.unsqueeze(-1) * (b - a) - p).norm(dim=-1)  # (B, N, W)
    real = torch.arange(ways.shape[1]) < number.view(-1, 1, 1)
    on = off.masked_fill(~real, math.inf).amin(-1)
    assert (on < 1e-4).all()
    ends = torch.stack((crowd.goal, crowd.home), dim=2)[:, :, None]  # (B, N, 1, 2, 2)
    segments = ways[:, None]
    match = ((ends - segments).norm(dim=-1).amax(-1) < 1e-4) | (
        (ends - segments.flip(3)).norm(dim=-1).amax(-1) < 1e-4
    )
    assert (match & real).any(-1).all()


def test_the_walkway_layout_needs_a_scenario_with_walkways():
    with pytest.raises(ValueError, match="env.scenario=junction and doorway"):
        gdrl.GuideDogEnv(batch_size=[2], pool_size=2, pedestrians={"count": 2, "layout": "walkway"})


# ------------------------------------------------------------------ past a standing pair
def _walking_at_the_pair(tmp_path, rows, backend="auto"):
    """A corridor ``rows`` cells of 0.1 m across (two of them walls), the pair standing on its
    centre line at x = 3 m facing +x, and one ORCA person 0.5 m across at x = 6.5 m walking at
    1 m/s to x = 0.4 m: the env, its first observation and the SLOWER action (standing)."""
    from tests.conftest import write_ros_map

    corridor = np.zeros((rows, 130), dtype=bool)
    corridor[[0, -1], :] = True
    corridor[:, [0, -1]] = True
    path = write_ros_map(tmp_path, corridor, resolution=0.1)
    y = rows * 0.1 / 2
    env = gdrl.GuideDogEnv(
        batch_size=[1], scenario="map", map_file=path, start=[3.0, y, 0.0], goal=[11.5, y],
        lidar={"compile": False}, backend=backend,
        actions={"target_speeds": [0.0, 0.12, 0.24, 0.36], "initial_speed_level": 0},
        pedestrians={"count": 1, "model": "orca", "speed": [1.0, 1.0], "radius": [0.25, 0.25]},
    )  # fmt: skip
    td = env.reset()
    crowd = env.crowd
    crowd.position[:] = torch.tensor([6.5, y])
    crowd.goal[:] = torch.tensor([0.4, y])
    crowd.velocity.zero_()
    crowd.walked.zero_()
    return env, td, env.action_set.names.index("SLOWER")


@pytest.mark.parametrize("backend", ["torch", "auto"])
def test_a_person_squeezes_past_a_pair_standing_in_a_narrow_corridor(tmp_path, backend):
    """A 1.9 m corridor, the pair standing on its centre line: a person 0.5 m across walking
    at it from 3.5 m ahead cannot keep the 0.3 m margin beside the robot (0.305 m discs) and
    the wall, so they pass closer: behind the follower within 30 s, never
    overlapping the pair or a wall by more than 1 cm."""
    from gdrl.safety.people import body_gaps

    env, td, still = _walking_at_the_pair(tmp_path, 21, backend)
    crowd = env.crowd
    deepest, farthest = math.inf, math.inf
    for _ in range(60):
        td["action"] = torch.tensor([still])
        td = env.step_mdp(env.step(td))
        gaps = body_gaps(env.pair, env._state, crowd.position, crowd.radius)
        deepest = min(deepest, min(float(g.min()) for g in gaps.values()))
        deepest = min(deepest, float(wall_gaps(env.pool.grids, torch.tensor([0]),
                                               crowd.position)[0] - 0.25))  # fmt: skip
        farthest = min(farthest, float(crowd.position[0, 0, 0]))
    follower = env.pair.follower_pose(env._state)[0, 0]
    assert farthest < float(follower) - 0.5
    assert deepest > -0.01


def test_a_person_whose_way_a_standing_pair_shuts_turns_back(tmp_path):
    """A 1.2 m corridor, the pair standing across its width (0.5 m robot, 0.35 m either side):
    a person 0.5 m across walking at it from 3 m ahead cannot pass; slower than 0.1 m/s for
    5 s, they take another goal (``layout: free``: a new free point) instead of waiting for ever."""
    env, td, still = _walking_at_the_pair(tmp_path, 14)
    crowd = env.crowd
    for _ in range(40):  # 20 s: they slow down as they near the pair, then stand
        td["action"] = torch.tensor([still])
        td = env.step_mdp(env.step(td))
        if (crowd.goal[0, 0] - torch.tensor([0.4, 0.7])).norm() > 0.1:
            break
    assert (crowd.goal[0, 0] - torch.tensor([0.4, 0.7])).norm() > 0.1
    assert float(crowd.position[0, 0, 0]) > 3.0  # they never got past


@pytest.mark.parametrize(
    ("suite", "scenario", "count"),
    [("corridor_passing", "corridor", 4), ("junction", "junction", 4), ("doorway", "doorway", 3)],
)
def test_the_passage_suites_build_their_world_and_people(suite, scenario, count):
    """``env/crowd=NAME`` sets the scenario and its ORCA people, who start clear of the pair."""
    from gdrl.sim.people import PairBodies, nearest

    cfg = composed(f"env/crowd={suite}", config_name="evaluate")
    env = gdrl.make_env(cfg.env, batch_size=[8], pool_size=8, lidar={"compile": False})
    env.reset()
    crowd = env.crowd
    assert env.config.scenario == scenario and crowd.cfg.model == "orca"
    assert crowd.position.shape[1] == count
    bodies = PairBodies.between(env.pair, env._state, env._state, env.dt)
    assert (nearest(bodies, crowd.position, crowd.radius)[0] >= 0.7 - 1e-4).all()
    if suite == "corridor_passing":  # the route's points, 0.4 m to the walker's right
        route = env.crowd.route[env.pool.map_index[env._episode]]
        off = torch.cdist(crowd.goal, route).amin(-1)
        assert ((off - 0.4).abs() < 1e-4).all()
