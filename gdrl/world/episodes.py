"""Episodes drawn on one map: a start pose that passes the start rule, a goal, the global path.

:class:`MapEpisodes` holds one map's grids and planner and draws its episodes;
:mod:`gdrl.world.scenarios` builds pools of them. The start rule (``start_clearance``) is
described there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from gdrl.sim.grid import GridStack
from gdrl.sim.robot import GuidePair
from gdrl.world.planning import GridPlanner, NoPathError

__all__ = ["Episode", "MapEpisodes", "corridor_episode", "fixed_start_random_goal"]


@dataclass
class Episode:
    map_id: int
    start: np.ndarray
    goal: np.ndarray
    path: np.ndarray
    walkways: np.ndarray | None = None  # (W, 2, 2) [m] where its people walk (a passage's)


class MapEpisodes:
    """Draws valid episodes on one map."""

    def __init__(
        self, occupied, grids: GridStack, pair: GuidePair, start_clearance: str = "margin"
    ):
        self.occupied = occupied
        self.grids = grids
        self.map_id = 0  # index into `grids`, which holds this one map
        self.pair = pair
        self.start_clearance = start_clearance
        # the start check's own pair: the cane always counts, whatever the env collides
        self.start_pair = GuidePair(pair.robot, spacing=grids.resolution / 2, collide_cane=True)
        self.inflated = grids.inflated[0].numpy()
        self.planner = GridPlanner(
            occupied,
            grids.distance[0].numpy(),
            resolution=grids.resolution,
            origin=grids.origin,
            lethal_radius=pair.robot.width / 2,
        )

    def pose_is_free(self, poses: np.ndarray) -> np.ndarray:
        """Which robot poses ``(N, 3)`` leave robot and follower (straight behind) collision-free."""
        state = self.pair.straight_state(torch.as_tensor(poses, dtype=torch.float32))
        index = torch.full((len(poses),), self.map_id, dtype=torch.long)
        robot, follower = self.pair.collisions(self.grids, index, state)
        return (~robot & ~follower).numpy()

    def start_is_clear(self, poses: np.ndarray) -> np.ndarray:
        """Which drawn start poses ``(N, 3)`` pass ``start_clearance``: with ``"margin"``, the
        robot, the cane and the follower straight behind all outside the inflated zone."""
        if self.start_clearance == "contact":
            return self.pose_is_free(poses)
        state = self.start_pair.straight_state(torch.as_tensor(poses, dtype=torch.float32))
        index = torch.full((len(poses),), self.map_id, dtype=torch.long)
        robot, follower = self.start_pair.collisions(self.grids, index, state, inflated=True)
        return (~robot & ~follower).numpy()

    def could_start_at(self, xy, headings: int = 16) -> bool:
        """Whether some heading of ``headings`` evenly spaced ones passes :meth:`start_is_clear`
        at ``xy``: a necessary test for any start there, far cheaper than a path search."""
        yaw = np.arange(headings) * (2 * math.pi / headings)
        poses = np.column_stack((np.full(headings, xy[0]), np.full(headings, xy[1]), yaw))
        return bool(self.start_is_clear(poses).any())

    def heading_along(self, path: np.ndarray, lookahead: float = 1.0) -> float:
        arc = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))))
        i = int(np.searchsorted(arc, min(lookahead, arc[-1])))
        d = path[min(i, len(path) - 1)] - path[0]
        return float(math.atan2(d[1], d[0]))

    def free_cells(self) -> np.ndarray:
        return np.argwhere(~self.inflated)

    def episode(
        self, start_xy, goal_xy, yaw: float | None = None, *, drawn: bool = True
    ) -> Episode | None:
        """The episode from ``start_xy`` to ``goal_xy``; ``None`` if the start pose fails its
        check (:meth:`start_is_clear` for a ``drawn`` start, else :meth:`pose_is_free`)."""
        path = self.planner.path(start_xy, goal_xy)
        if yaw is None:
            yaw = self.heading_along(path)
        start = np.array([start_xy[0], start_xy[1], yaw])
        check = self.start_is_clear if drawn else self.pose_is_free
        if not check(start[None])[0]:
            return None
        return Episode(self.map_id, start, np.asarray(goal_xy[:2], dtype=np.float64), path)

    def drawn_episode(self, start_xy, goal_xy) -> Episode | None:
        """:meth:`episode` for a drawn start, ``None`` where start and goal are not connected."""
        try:
            return self.episode(start_xy, goal_xy)
        except NoPathError:
            return None

    def random_episode(self, rng, min_goal_distance: float, tries: int | None = None, goal=None):
        cells = self.free_cells()
        if len(cells) == 0:
            return None
        if tries is None:  # most margin rejections cost no path search
            tries = 200 if self.start_clearance == "margin" else 50
        for _ in range(tries):
            start_cell = tuple(cells[rng.integers(len(cells))])
            start_xy = self.planner.centre_of(np.array(start_cell))
            # cheap, before the shortest-path search ("contact" draws as it always has)
            if self.start_clearance == "margin" and not self.could_start_at(start_xy):
                continue
            if goal is None:
                dist, _ = self.planner.distances_from(start_cell)
                far = np.argwhere(np.isfinite(dist) & (dist >= min_goal_distance) & ~self.inflated)
                if len(far) == 0:
                    continue
                goal_xy = self.planner.centre_of(far[rng.integers(len(far))])
            else:
                goal_xy = np.asarray(goal, dtype=np.float64)
            episode = self.drawn_episode(start_xy, goal_xy)
            if episode is not None:
                return episode
        return None


def fixed_start_random_goal(on_map: MapEpisodes, rng, start, min_goal: float):
    cell = on_map.planner.cell_of(start)
    on_map.planner.allow(cell)
    dist, pred = on_map.planner.distances_from(cell)
    far = np.argwhere(np.isfinite(dist) & (dist >= min_goal) & ~on_map.inflated)
    if len(far) == 0:
        return None
    goal_xy = on_map.planner.centre_of(far[rng.integers(len(far))])
    goal_cell = on_map.planner.cell_of(goal_xy)
    path = on_map.planner.path_from_predecessors(pred, cell, goal_cell, start, goal_xy, dist)
    return Episode(0, np.asarray(start, dtype=np.float64), goal_xy, path)


def corridor_episode(on_map: MapEpisodes, line: np.ndarray, width: float, pair: GuidePair):
    """Start near one end of the corridor (room for the follower behind), goal at the other."""
    robot = pair.robot
    behind = robot.hitch + robot.cane_length + robot.follower_radius + 0.3
    first = line[1] - line[0]
    first_length = np.linalg.norm(first)
    if first_length <= behind + robot.length:
        return None
    start_xy = line[0] + first / first_length * behind
    last = line[-1] - line[-2]
    goal_xy = line[-1] - last / np.linalg.norm(last) * min(width / 2, 1.0)
    try:
        return on_map.episode(start_xy, goal_xy, yaw=float(math.atan2(first[1], first[0])))
    except NoPathError:
        return None
