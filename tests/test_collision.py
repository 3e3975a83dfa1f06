"""Grid lookups and body collisions: the footprint is a rectangle, the follower a disc."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from gdrl.sim import kinematics
from gdrl.sim.grid import GridStack
from gdrl.sim.robot import GuidePair, RobotConfig
from tests.conftest import open_grid, stack


def pair(**kw) -> GuidePair:
    return GuidePair(RobotConfig(), spacing=0.1, **kw)


def test_off_the_map_is_occupied_and_cells_map_to_coordinates():
    grid = open_grid(10, 10, wall=False)
    grid[2, 3] = True  # x in [0.6, 0.8), y in [0.4, 0.6)
    grids = stack(grid)
    pts = torch.tensor([[[0.7, 0.5], [0.5, 0.5], [-0.1, 1.0], [1.0, 2.1]]])
    assert grids.is_occupied(torch.zeros(1, dtype=torch.long), pts).tolist() == [
        [True, False, True, True]
    ]


def test_inflation_and_clearance_bounds():
    grid = open_grid(20, 20, wall=False)
    grid[10, 10] = True
    grids = GridStack.from_numpy(grid, resolution=0.1, safety_margin=0.25)
    inflated = grids.inflated[0].numpy()
    assert inflated[10, 12] and not inflated[10, 13]  # centre distances 0.2 and 0.3 m
    # clearance is a lower bound on the true distance from any point of the cell to the obstacle
    clearance = grids.clearance[0].numpy()
    assert clearance[10, 15] == pytest.approx(0.5 - math.sqrt(2) * 0.1, abs=1e-6)
    assert clearance[10, 15] <= 0.5 - 0.1  # true: the nearest points are 0.4 m apart


def test_rectangle_footprint_not_a_point():
    grid = open_grid(100, 100, wall=False)
    grid[50, 55] = True  # cell x in [11.0, 11.2), y in [10.0, 10.2)
    grids = stack(grid)
    p = pair()
    idx = torch.zeros(2, dtype=torch.long)
    # centre 0.4 m from the cell, robot heading +x: the front edge (0.35 m ahead) stops 0.05 m short
    # in one case and reaches 0.05 m into the cell in the other; the centre is free in both.
    state = torch.tensor([[10.6, 10.1, 0.0, 0.0], [10.7, 10.1, 0.0, 0.0]])
    robot, _ = p.collisions(grids, idx, state)
    assert robot.tolist() == [False, True]
    # a corner: the cell touches only the front-left corner of the footprint
    state = torch.tensor([[10.7, 9.8, 0.0, 0.0], [10.7, 9.6, 0.0, 0.0]])
    robot, _ = p.collisions(grids, idx, state)
    assert robot.tolist() == [True, False]


def test_follower_disc_collision():
    grid = open_grid(100, 100, wall=False)
    grid[50, 40] = True  # x in [8.0, 8.2)
    grids = stack(grid)
    p = pair()
    # robot at x; follower centre at x - 0.35 - 1.5, its rim 0.25 further back
    xs = [8.2 + 2.1 + 0.06, 8.2 + 2.1 - 0.06, 8.1 + 1.85]
    state = torch.tensor([[x, 10.1, 0.0, 0.0] for x in xs])
    robot, follower = p.collisions(grids, torch.zeros(3, dtype=torch.long), state)
    assert follower.tolist() == [False, True, True]
    assert not robot.any()


def test_cane_segment_is_optional():
    grid = open_grid(100, 100, wall=False)
    grid[50, 45] = True  # a thin post under the cane (x in [9.0, 9.2))
    grids = stack(grid)
    state = torch.tensor([[10.0, 10.1, 0.0, 0.0]])  # hitch at 9.65, follower at 8.15
    idx = torch.zeros(1, dtype=torch.long)
    assert not pair().collisions(grids, idx, state)[1].item()
    assert pair(collide_cane=True).collisions(grids, idx, state)[1].item()


def test_no_tunnelling_through_a_one_cell_wall_at_top_speed():
    grid = open_grid(100, 100, wall=False)
    grid[:, 60] = True  # one cell (0.2 m) thick wall at x = 12.0
    grids = stack(grid)
    p = pair()
    state = torch.tensor([[10.0, 10.0, 0.0, 0.0]])
    idx = torch.zeros(1, dtype=torch.long)
    hit_at = None
    for _ in range(40):
        state = kinematics.step(state, 0.36, 0.0, 0.5, cane_length=1.5, hitch_offset=0.35)
        robot, _ = p.collisions(grids, idx, state)
        if robot.item():
            hit_at = float(state[0, 0])
            break
    assert hit_at is not None and hit_at < 12.0


def test_cane_too_short_for_the_footprint_is_refused():
    with pytest.raises(ValueError, match="cane_length"):
        GuidePair(RobotConfig(cane_length=0.2, hitch_offset=0.0), spacing=0.1)
    with pytest.raises(ValueError, match="hitch_offset"):
        RobotConfig(hitch_offset=-1.0).validate()


def test_footprint_points_are_within_half_a_cell():
    p = pair()
    pts = p.robot_points.numpy()
    assert pts[:, 0].min() == pytest.approx(-0.35) and pts[:, 0].max() == pytest.approx(0.35)
    xs = np.unique(pts[:, 0].round(6))
    assert np.diff(xs).max() <= 0.1 + 1e-6
