"""``env.route=lattice``: local targets along the pair's planned route instead of the grid's path."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import gdrl.baselines.routes as routes
from gdrl import GuideDogEnv
from gdrl.baselines.feasibility import ORACLE
from gdrl.baselines.lattice import LatticePlanner

SMALL = {"lidar": {"compile": False}}


def _distance_to_polyline(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    a, b = line[:-1], line[1:]
    ab = b - a
    t = np.clip(((points[:, None] - a) * ab).sum(-1) / np.maximum((ab**2).sum(-1), 1e-12), 0, 1)
    nearest = a + t[..., None] * ab
    return np.linalg.norm(points[:, None] - nearest, axis=-1).min(axis=1)


def test_with_routes_places_targets_every_spacing_along_each_route_to_its_goal():
    env = GuideDogEnv(batch_size=[1], scenario="random", pool_size=2, seed=0, **SMALL)
    pool = env.pool
    bend = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 3.0]])
    straight = np.array([[0.0, 0.0], [2.4, 0.0]])
    routed = pool.with_routes([bend, straight], spacing=1.0)
    expected = [[1, 0], [2, 0], [3, 0], [3, 1], [3, 2], [3, 3]]
    assert routed.num_targets.tolist() == [6, 2]
    assert torch.allclose(routed.targets[0], torch.tensor(expected, dtype=torch.float32))
    # the short one: a target at 2 m would leave 0.4 m to the goal, less than half the spacing
    assert torch.allclose(routed.targets[1, :2], torch.tensor([[1.0, 0.0], [2.4, 0.0]]))
    assert torch.equal(routed.targets[1, 2:], routed.targets[1, 1:2].expand(4, 2))  # the goal pads
    assert torch.equal(routed.path_length, pool.path_length) and routed.paths is pool.paths
    assert routed.num_targets.dtype == torch.long
    half = pool.with_routes([None, straight], spacing=1.0)  # the first keeps its own targets
    n = int(pool.num_targets[0])
    assert int(half.num_targets[0]) == n and torch.equal(half.targets[0, :n], pool.targets[0, :n])
    assert torch.allclose(half.targets[1, :2], routed.targets[1, :2])
    with pytest.raises(ValueError, match="1 routes for 2 episodes"):
        pool.with_routes([bend], spacing=1.0)


def test_lattice_targets_lie_on_the_oracles_plan_of_the_grid_targets():
    kw = {"batch_size": [3], "scenario": "corridor", "pool_size": 3, "seed": 1, **SMALL}
    grid = GuideDogEnv(feasibility="all", **kw)
    env = GuideDogEnv(route="lattice", **kw)
    assert env.feasibility is not None and env.feasibility.checked >= 3  # auto checked them all
    assert env.routes.planned == 3 and env.routes.kept == 0
    plan = LatticePlanner(grid, **ORACLE).plan_episodes()
    assert bool(plan.found.all())
    moved = 0.0
    for e in range(3):
        n = int(env.pool.num_targets[e])
        targets = env.pool.targets[e, :n].numpy()
        route = plan.states[e, : int(plan.length[e]) + 1, :2].numpy()
        route = np.concatenate((route, grid.pool.goal[e : e + 1].numpy()))
        assert _distance_to_polyline(targets, route).max() < 1e-3
        assert np.allclose(targets[-1], grid.pool.goal[e].numpy())
        gaps = np.linalg.norm(np.diff(np.concatenate((route[:1], targets)), axis=0), axis=1)
        spacing = env.config.target_spacing  # a chord is no longer than its arc; the goal may
        assert (gaps[:-1] <= spacing + 1e-4).all() and gaps[-1] < 1.5 * spacing  # be 1.5 on
        k = min(n, int(grid.pool.num_targets[e]))
        moved += float((env.pool.targets[e, :k] - grid.pool.targets[e, :k]).norm(dim=-1).mean())
    assert moved > 0.05  # the targets did move off the grid's path


def test_an_episode_without_a_plan_keeps_its_grid_targets(monkeypatch):
    monkeypatch.setitem(ORACLE, "max_expansions", 1)  # no plan can be found
    kw = {"batch_size": [2], "scenario": "corridor", "pool_size": 2, "seed": 1, **SMALL}
    grid = GuideDogEnv(feasibility="none", **kw)
    env = GuideDogEnv(route="lattice", pool=grid.pool, **kw)  # a given pool: routed, not checked
    assert env.feasibility is None
    assert (env.routes.planned, env.routes.kept) == (0, 2)
    assert torch.equal(env.pool.targets, grid.pool.targets)


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"route": "voronoi"}, "env.route must be grid or lattice, got 'voronoi'"),
        ({"route": "lattice", "feasibility": "none"}, "needs env.feasibility auto or all"),
    ],
)
def test_bad_routes_name_their_key(overrides, message):
    with pytest.raises(ValueError, match=message):
        GuideDogEnv(batch_size=[1], scenario="random", pool_size=2, **overrides, **SMALL)


def test_without_a_route_planner_a_lattice_route_is_an_error(monkeypatch):
    monkeypatch.delitem(routes.ROUTE_PLANNERS, "lattice")
    with pytest.raises(RuntimeError, match="env.route=lattice: no route planner"):
        GuideDogEnv(batch_size=[1], scenario="corridor", pool_size=1, seed=1, route="lattice")
