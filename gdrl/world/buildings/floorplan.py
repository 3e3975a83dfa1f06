"""``scenario=floorplan``: a building placed on the map, and an episode from a room to another.

The plan (:mod:`.layout`) is drawn in its own frame, furnished (:mod:`.furniture`), turned so
its main corridor runs along x or y, mirrored at random, and placed at a random offset; the map
outside it is solid. An episode starts in a room and ends in another whose shortest path from
the start, on the grid the robot fits through, is ``route_length`` long.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gdrl.world.buildings.config import FloorplanConfig
from gdrl.world.buildings.doors import DOOR
from gdrl.world.buildings.furniture import furnish
from gdrl.world.buildings.layout import _Cells, draw_plan
from gdrl.world.episodes import Episode, MapEpisodes
from gdrl.world.planning import GridPlanner

__all__ = ["Building", "building_episode", "floorplan_map"]


@dataclass
class Building:
    """A building on a map: ``grid`` ``(H, W)`` occupied, ``rooms`` ``(H, W)`` the room of each
    cell (0 corridor or door, -1 wall, solid or furniture), ``doors`` how many it has."""

    grid: np.ndarray
    rooms: np.ndarray
    doors: int
    halls: int


def floorplan_map(rng: np.random.Generator, shape, resolution: float, cfg) -> Building:
    """A furnished building on a ``shape`` = ``(H, W)`` grid of ``resolution`` [m]."""
    cfg = cfg or FloorplanConfig()
    h, w = shape
    along_y = bool(rng.random() < 0.5)  # the main corridor runs along y
    room_u, room_v = (h, w) if along_y else (w, h)  # cells the plan may take, border kept
    sizes = rng.uniform(*cfg.size, size=2) / resolution
    nu, nv = min(round(sizes[0]), room_u - 2), min(round(sizes[1]), room_v - 2)
    if min(nu, nv) < round(cfg.size[0] / resolution) - 1:
        raise ValueError(
            f"env.floorplan.size: a {cfg.size[0]} m building does not fit a "
            f"{w * resolution:.1f} x {h * resolution:.1f} m map (env.map_size)"
        )
    plan = draw_plan(rng, nu, nv, resolution, cfg)
    label = np.where(furnish(rng, plan, _Cells(resolution, cfg), cfg), -1, plan.label)
    label = np.where(label == DOOR, 0, label)
    label = label[:: 1 - 2 * int(rng.integers(2)), :: 1 - 2 * int(rng.integers(2))]
    if along_y:
        label = label.T
    rooms = np.full((h, w), -1, dtype=np.int32)
    r0 = int(rng.integers(1, h - label.shape[0]))
    c0 = int(rng.integers(1, w - label.shape[1]))
    rooms[r0 : r0 + label.shape[0], c0 : c0 + label.shape[1]] = label
    return Building(rooms < 0, rooms, len(plan.doors), len(plan.halls))


def building_episode(
    on_map: MapEpisodes, building: Building, rng, cfg: FloorplanConfig, tries: int = 20
) -> Episode | None:
    """An episode from a room to another ``route_length`` away (module docstring); ``None``
    when ``tries`` starts find none."""
    planner = on_map.planner
    # lengths, not costs: the same passable cells, one unit a metre
    geodesic = GridPlanner(
        on_map.occupied,
        planner.distance,
        resolution=planner.resolution,
        origin=planner.origin,
        lethal_radius=planner.lethal_radius,
        inflation_cost=0.0,
    )
    in_room = (building.rooms > 0) & ~on_map.inflated
    cells = np.argwhere(in_room & geodesic.passable)
    low, high = cfg.route_length
    for _ in range(tries if len(cells) else 0):  # a few starts per building, at build time
        start = tuple(cells[rng.integers(len(cells))])
        start_xy = planner.centre_of(np.array(start))
        if not on_map.could_start_at(start_xy):
            continue
        dist, _ = geodesic.distances_from(start)
        far = in_room & (dist >= low) & (dist <= high) & (building.rooms != building.rooms[start])
        goals = np.argwhere(far)
        if len(goals) == 0:
            continue
        goal_xy = planner.centre_of(goals[rng.integers(len(goals))])
        episode = on_map.drawn_episode(start_xy, goal_xy)
        if episode is not None:
            return episode
    return None
