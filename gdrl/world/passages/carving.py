"""What the passage generators share: carving axis-aligned free boxes out of a full grid, and
the :class:`Passage` they return."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["Passage", "box", "carve", "check_range", "inside"]


@dataclass
class Passage:
    """A generated map with the pair's route and its people's walkways (package docstring)."""

    grid: np.ndarray  # (H, W) bool, occupied
    line: np.ndarray  # (P, 2) [m] the pair's route: start end, turns, goal end
    width: float  # [m] the corridor's free width
    walkways: np.ndarray  # (W, 2, 2) [m] segments people walk to and fro


def check_range(bounds: Sequence[float], name: str, minimum: float) -> None:
    low, high = bounds
    if not minimum <= low <= high:
        raise ValueError(
            f"{name}: expected [low, high] with {minimum} <= low <= high, got {list(bounds)}"
        )


def inside(shape, resolution: float, boxes) -> np.ndarray:
    """``(H, W)``: the cells whose centre lies inside one of ``boxes`` ``(M, 2, 2)`` (lowest
    and highest ``(x, y)`` [m])."""
    boxes = np.asarray(boxes, dtype=float).reshape(-1, 2, 2)
    h, w = shape
    x = (np.arange(w) + 0.5) * resolution
    y = (np.arange(h) + 0.5) * resolution
    low, high = boxes[:, 0], boxes[:, 1]  # (M, 2)
    inside_x = (x >= low[:, None, 0]) & (x <= high[:, None, 0])  # (M, W)
    inside_y = (y >= low[:, None, 1]) & (y <= high[:, None, 1])  # (M, H)
    return (inside_y[:, :, None] & inside_x[:, None, :]).any(axis=0)


def carve(shape, resolution: float, free, walls=(), openings=()) -> np.ndarray:
    """A ``(H, W)`` grid, occupied but inside the ``free`` boxes (see :func:`inside`), then
    occupied again inside ``walls`` and free again inside ``openings``; the map's one-cell
    border stays occupied."""
    grid = ~inside(shape, resolution, free)
    if len(walls):
        grid |= inside(shape, resolution, walls)
    if len(openings):
        grid &= ~inside(shape, resolution, openings)
    grid[[0, -1], :] = True
    grid[:, [0, -1]] = True
    return grid


def box(a: np.ndarray, b: np.ndarray, half_width: float) -> np.ndarray:
    """The axis-aligned box ``(2, 2)`` round the axis-aligned segment ``a``-``b``, ``half_width``
    to either side of it and beyond its ends."""
    return np.stack((np.minimum(a, b) - half_width, np.maximum(a, b) + half_width))
