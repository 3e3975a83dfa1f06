"""Global path on the inflated grid and the local targets along it (the paper's green stars).

The path is a shortest path on the 8-connected grid, found with ``scipy.sparse.csgraph.dijkstra``
over a costmap built as a ROS costmap's inflation layer builds it:

* cells whose centre is closer to an obstacle than ``lethal_radius`` (the robot's inscribed radius,
  half its width) cannot be crossed: the robot would not fit;
* beyond it a cell costs ``1 + inflation_cost * exp(-decay * (d - lethal_radius))`` per metre, so
  paths keep to the middle of free space and avoid squeezing past obstacles where they can.

A fixed start or goal inside the lethal band still gets a path: its own cell is always passable.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

__all__ = ["GridPlanner", "NoPathError", "local_targets"]

_NEIGHBOURS = ((0, 1), (1, 0), (1, 1), (1, -1))  # each undirected 8-neighbour edge once


class NoPathError(ValueError):
    """Start and goal are not connected through free space."""


class GridPlanner:
    """Shortest paths on one map. Cells are ``(row, col)``; positions are world ``(x, y)`` [m]."""

    def __init__(
        self,
        occupied: np.ndarray,
        distance: np.ndarray,
        *,
        resolution: float,
        origin: tuple[float, float] = (0.0, 0.0),
        lethal_radius: float = 0.0,
        inflation_cost: float = 10.0,
        decay: float = 3.0,
    ) -> None:
        """``distance``: cell-centre distance to the nearest obstacle [m] (``GridStack.distance``)."""
        self.shape = occupied.shape
        self.resolution = resolution
        self.origin = origin
        self.occupied = occupied
        self.distance = distance
        self.lethal_radius = lethal_radius
        cost = 1.0 + inflation_cost * np.exp(-decay * np.clip(distance - lethal_radius, 0.0, None))
        passable = ~occupied & (distance >= lethal_radius)
        self.cost, self.passable = cost, passable
        self._build(passable)

    def _build(self, passable: np.ndarray) -> None:
        h, w = self.shape
        cost, resolution = self.cost, self.resolution
        ids = np.arange(h * w).reshape(h, w)
        rows, cols, weights = [], [], []
        for dr, dc in _NEIGHBOURS:  # four edge directions, each a whole-grid array operation
            r0, r1 = max(0, -dr), h - max(0, dr)
            c0, c1 = max(0, -dc), w - max(0, dc)
            a = (slice(r0, r1), slice(c0, c1))
            b = (slice(r0 + dr, r1 + dr), slice(c0 + dc, c1 + dc))
            ok = passable[a] & passable[b]
            length = resolution * np.hypot(dr, dc)
            rows.append(ids[a][ok])
            cols.append(ids[b][ok])
            weights.append(length * 0.5 * (cost[a][ok] + cost[b][ok]))
        rows, cols, weights = map(np.concatenate, (rows, cols, weights))
        n = h * w
        self.graph = coo_matrix((weights, (rows, cols)), shape=(n, n)).tocsr()

    def cell_of(self, xy) -> tuple[int, int]:
        col = int(np.floor((xy[0] - self.origin[0]) / self.resolution))
        row = int(np.floor((xy[1] - self.origin[1]) / self.resolution))
        return row, col

    def centre_of(self, cells: np.ndarray) -> np.ndarray:
        """Cell ``(row, col)`` array ``(..., 2)`` to world centres ``(..., 2)`` ``(x, y)``."""
        cells = np.asarray(cells, dtype=np.float64)
        x = self.origin[0] + (cells[..., 1] + 0.5) * self.resolution
        y = self.origin[1] + (cells[..., 0] + 0.5) * self.resolution
        return np.stack((x, y), axis=-1)

    def allow(self, *cells: tuple[int, int]) -> None:
        """Makes ``cells`` passable (if not occupied): a fixed start or goal near a wall."""
        blocked = [c for c in cells if not self.passable[c] and not self.occupied[c]]
        if blocked:
            passable = self.passable.copy()
            for c in blocked:
                passable[c] = True
            self.passable = passable
            self._build(passable)

    def distances_from(self, cell: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """Path cost from ``cell`` to every cell ``(H, W)`` (inf if unreachable) and predecessors."""
        start = cell[0] * self.shape[1] + cell[1]
        dist, pred = dijkstra(self.graph, directed=False, indices=start, return_predecessors=True)
        return dist.reshape(self.shape), pred

    def path(self, start_xy, goal_xy) -> np.ndarray:
        """Waypoints ``(P, 2)`` [m] from ``start_xy`` to ``goal_xy``, both included."""
        start, goal = self.cell_of(start_xy), self.cell_of(goal_xy)
        self.allow(start, goal)
        dist, pred = self.distances_from(start)
        return self.path_from_predecessors(pred, start, goal, start_xy, goal_xy, dist)

    def path_from_predecessors(self, pred, start, goal, start_xy, goal_xy, dist=None) -> np.ndarray:
        w = self.shape[1]
        goal_id = goal[0] * w + goal[1]
        start_id = start[0] * w + start[1]
        if (dist is not None and not np.isfinite(dist[goal])) or (
            goal_id != start_id and pred[goal_id] < 0
        ):
            raise NoPathError(f"no path from {tuple(start_xy)} to {tuple(goal_xy)}")
        chain = [goal_id]
        while chain[-1] != start_id:  # walking back the predecessor chain: path length, not worlds
            chain.append(int(pred[chain[-1]]))
        cells = np.array([(i // w, i % w) for i in chain[::-1]])
        points = self.centre_of(cells)
        points[0] = start_xy[:2]
        points[-1] = goal_xy[:2]
        return points


def local_targets(path: np.ndarray, spacing: float) -> np.ndarray:
    """Points ``(T, 2)`` every ``spacing`` metres of arc length along ``path``; the last is the goal."""
    if spacing <= 0:
        raise ValueError(f"target_spacing must be > 0 [m], got {spacing}")
    segment = np.linalg.norm(np.diff(path, axis=0), axis=1)
    arc = np.concatenate(([0.0], np.cumsum(segment)))
    total = arc[-1]
    if total <= 0:
        return path[-1:].copy()
    stations = np.arange(spacing, total, spacing)
    if stations.size and total - stations[-1] < 0.5 * spacing:
        stations = stations[:-1]  # no target right before the goal
    xs = np.interp(stations, arc, path[:, 0])
    ys = np.interp(stations, arc, path[:, 1])
    return np.concatenate((np.stack((xs, ys), axis=1), path[-1:]), axis=0)
