"""How hard an episode is, from its global path and its map: what results are reported by.

* ``narrowest`` [m]: the clear width where the global path is narrowest, ``2 d - res`` for the
  smallest distance ``d`` from a path cell's centre to an obstacle cell's centre (a door of
  ``n`` whole cells, passed through its middle cell, gives ``n`` cells to within one).
* ``sharp_turns``: how many times the path turns tighter than the pair's steady circle, the
  smallest robot turn radius at which the hitch angle settles within ``max_hitch_angle``
  (:func:`steady_turn_limit`). The path is resampled every 0.1 m and smoothed over 1 m (a grid
  path's 45 degree staircase is no turn); a turn is a run of points where the heading changes by
  more than ``1 m / limit`` over the next metre, runs less than a metre apart counting as one.
  A turn the pair could take wider, where the room allows, still counts: it is a proxy.
* ``difficulty``: 0 (easy, up to 3 sharp turns), 1 (moderate, 4 or 5) or 2 (hard, 6 or more).
  Measured on 128 episodes each (seed 1): 100/26/2 of random maps, 114/13/1 of corridors and
  21/58/49 of floor plans are easy/moderate/hard.
"""

from __future__ import annotations

import numpy as np

from gdrl.sim.robot import RobotConfig

__all__ = ["LEVELS", "level", "narrowest", "sharp_turns", "steady_turn_limit"]

LEVELS = ("easy", "moderate", "hard")  # difficulty 0, 1, 2
_STEP = 0.1  # [m] resampling
_WINDOW = 1.0  # [m] smoothing, and the arc a heading change is measured over


def steady_turn_limit(robot: RobotConfig) -> float:
    """[m] the smallest robot turn radius whose steady hitch angle is within the jackknife
    limit (bisection on :meth:`RobotConfig.steady_hitch_angle`, which falls with the radius)."""
    low = max(robot.turn_radius_limit, 1e-6)
    high = max(4 * low, robot.cane_length + robot.hitch + 1.0)
    if robot.steady_hitch_angle(low * (1 + 1e-9)) <= robot.max_hitch_angle:
        return low
    for _ in range(60):  # to float precision
        mid = 0.5 * (low + high)
        low, high = (
            (low, mid) if robot.steady_hitch_angle(mid) <= robot.max_hitch_angle else (mid, high)
        )
    return high


def narrowest(path: np.ndarray, distance: np.ndarray, resolution: float, origin) -> float:
    """[m] the clear width at the path's narrowest cell (module docstring); ``distance`` is the
    map's ``(H, W)`` cell-centre distance field (``GridStack.distance``)."""
    cols = np.floor((path[:, 0] - origin[0]) / resolution).astype(int)
    rows = np.floor((path[:, 1] - origin[1]) / resolution).astype(int)
    rows = rows.clip(0, distance.shape[0] - 1)
    cols = cols.clip(0, distance.shape[1] - 1)
    return float(max(2 * distance[rows, cols].min() - resolution, 0.0))


def _resampled(path: np.ndarray) -> np.ndarray:
    """The path every ``_STEP`` metres of arc, smoothed by a ``_WINDOW`` moving average."""
    arc = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))))
    if arc[-1] < 2 * _WINDOW:
        return path[:1]
    s = np.arange(0.0, arc[-1], _STEP)
    points = np.stack((np.interp(s, arc, path[:, 0]), np.interp(s, arc, path[:, 1])), axis=1)
    k = round(_WINDOW / _STEP)
    kernel = np.ones(k) / k
    smooth = [
        np.convolve(np.pad(points[:, i], k, mode="edge"), kernel, "same")[k:-k] for i in (0, 1)
    ]
    return np.stack(smooth, axis=1)


def sharp_turns(path: np.ndarray, limit: float) -> int:
    """How many turns of ``path`` ``(P, 2)`` [m] are tighter than radius ``limit`` [m]."""
    points = _resampled(np.asarray(path, dtype=float))
    if len(points) < 3:
        return 0
    step = np.diff(points, axis=0)
    heading = np.unwrap(np.arctan2(step[:, 1], step[:, 0]))
    k = round(_WINDOW / _STEP)
    if len(heading) <= k:
        return 0
    change = np.abs(heading[k:] - heading[:-k])
    sharp = np.flatnonzero(change > _WINDOW / limit)
    if sharp.size == 0:
        return 0
    return int(1 + np.count_nonzero(np.diff(sharp) > k))


_HARDER = (4, 6)  # [sharp turns] from which an episode is moderate, and hard


def level(turns: int) -> int:
    """Difficulty 0, 1 or 2 of an episode with ``turns`` sharp turns (module docstring)."""
    return sum(int(turns) >= t for t in _HARDER)
