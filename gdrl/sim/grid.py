"""Occupancy grids, stacked: ``K`` maps of the same shape that many worlds index into.

Cell ``[i, j]`` covers ``x in [ox + j res, ox + (j + 1) res)``, ``y in [oy + i res, oy + (i + 1) res)``:
row 0 is the bottom of the map (the ROS convention for the lower-left ``origin``). Everything
outside the grid counts as occupied, so a world is always closed.

Two fields are derived once per map, on the host, with ``scipy.ndimage`` (a well-kept EDT rather
than a hand-written one):

* ``inflated`` -- cells within ``safety_margin`` of an obstacle (the paper's dotted zones), used by
  planning and the reward;
* ``clearance`` -- a lower bound, for any point of a free cell, on its distance to the nearest
  occupied cell [m]. It lets the LiDAR skip through open space safely (see :mod:`gdrl.sim.lidar`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from scipy import ndimage
from torch import Tensor

__all__ = ["GridStack", "distance_to_obstacles"]


def distance_to_obstacles(occupied: np.ndarray, resolution: float) -> np.ndarray:
    """Distance [m] from each cell centre to the nearest occupied cell centre (0 on obstacles).

    The map is padded with one ring of occupied cells first, so the outside counts as a wall.
    """
    padded = np.pad(occupied, 1, constant_values=True)
    distance = ndimage.distance_transform_edt(~padded, sampling=resolution)
    return distance[1:-1, 1:-1].astype(np.float32)


@dataclass
class GridStack:
    """``K`` occupancy grids of shape ``(H, W)`` sharing a resolution and an origin, on one device.

    Attributes:
        occupied: ``(K, H, W)`` bool.
        inflated: ``(K, H, W)`` bool, occupied or within ``safety_margin`` of it.
        clearance: ``(K, H, W)`` float32 [m], see the module docstring.
        distance: ``(K, H, W)`` float32 [m], cell-centre distance to the nearest obstacle.
        resolution: cell size [m].
        origin: ``(x, y)`` of the lower-left corner of cell ``[0, 0]`` [m].
        safety_margin: the inflation radius [m].
    """

    occupied: Tensor
    inflated: Tensor
    clearance: Tensor
    distance: Tensor
    resolution: float
    origin: tuple[float, float]
    safety_margin: float

    @property
    def march_field(self) -> Tensor:
        """``(K, H + 2, W + 2)``: the clearance in cells, -1 on obstacles and on a ring around the map.

        One gather tells a ray both "stop here" and "how far it may skip" (:mod:`gdrl.sim.lidar`).
        """
        cached = self.__dict__.get("_march_field")
        if cached is None:
            field = torch.where(self.occupied, -1.0, self.clearance / self.resolution)
            cached = torch.nn.functional.pad(field, (1, 1, 1, 1), value=-1.0).contiguous()
            self.__dict__["_march_field"] = cached
        return cached

    @classmethod
    def from_numpy(
        cls,
        occupied: np.ndarray,
        *,
        resolution: float,
        origin: tuple[float, float] = (0.0, 0.0),
        safety_margin: float = 0.3,
        device: torch.device | str = "cpu",
    ) -> GridStack:
        """Builds the stack from a ``(K, H, W)`` (or ``(H, W)``) boolean array."""
        if not resolution > 0:
            raise ValueError(f"resolution must be > 0 [m/cell], got {resolution}")
        if safety_margin < 0:
            raise ValueError(f"safety_margin must be >= 0 [m], got {safety_margin}")
        occupied = np.asarray(occupied, dtype=bool)
        if occupied.ndim == 2:
            occupied = occupied[None]
        if occupied.ndim != 3 or min(occupied.shape[1:]) < 2:
            raise ValueError(f"occupied must be (K, H, W) with H, W >= 2, got {occupied.shape}")
        distance = np.stack([distance_to_obstacles(o, resolution) for o in occupied])
        inflated = occupied | (distance <= safety_margin)
        # Any point of a cell is within res/sqrt(2) of its centre, and so is any point of the
        # nearest obstacle cell: the two squares are at least `distance - sqrt(2) res` apart.
        clearance = np.clip(distance - math.sqrt(2.0) * resolution, 0.0, None)
        as_tensor = lambda a: torch.as_tensor(a, device=device)  # noqa: E731
        return cls(
            occupied=as_tensor(occupied),
            inflated=as_tensor(inflated),
            clearance=as_tensor(clearance.astype(np.float32)),
            distance=as_tensor(distance),
            resolution=float(resolution),
            origin=(float(origin[0]), float(origin[1])),
            safety_margin=float(safety_margin),
        )

    @property
    def shape(self) -> tuple[int, int]:
        return tuple(self.occupied.shape[1:])  # type: ignore[return-value]

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` of the map [m]."""
        h, w = self.shape
        ox, oy = self.origin
        return ox, ox + w * self.resolution, oy, oy + h * self.resolution

    def to(self, device: torch.device | str) -> GridStack:
        return GridStack(
            self.occupied.to(device),
            self.inflated.to(device),
            self.clearance.to(device),
            self.distance.to(device),
            self.resolution,
            self.origin,
            self.safety_margin,
        )

    def cell_coordinates(self, points: Tensor) -> Tensor:
        """World points ``(..., 2)`` [m] to continuous cell coordinates ``(col, row)``."""
        origin = points.new_tensor(self.origin)
        return (points - origin) / self.resolution

    def flat_index(self, map_index: Tensor, points: Tensor) -> tuple[Tensor, Tensor]:
        """Flat indices into ``(K * H * W)`` of the cells holding ``points`` ``(B, ..., 2)``.

        ``map_index`` is ``(B,)``. Returns ``(index, inside)``; ``index`` is clamped into the grid
        and ``inside`` is False for points off the map.
        """
        h, w = self.shape
        cells = torch.floor(self.cell_coordinates(points)).long()
        col, row = cells[..., 0], cells[..., 1]
        inside = (col >= 0) & (col < w) & (row >= 0) & (row < h)
        base = map_index.reshape(map_index.shape + (1,) * (col.dim() - 1)) * (h * w)
        index = base + row.clamp(0, h - 1) * w + col.clamp(0, w - 1)
        return index, inside

    def lookup(self, field: Tensor, map_index: Tensor, points: Tensor, outside) -> Tensor:
        """Values of ``field`` ``(K, H, W)`` at ``points`` ``(B, ..., 2)``; ``outside`` off the map."""
        index, inside = self.flat_index(map_index, points)
        values = field.reshape(-1)[index]
        return torch.where(
            inside, values, torch.as_tensor(outside, dtype=field.dtype, device=field.device)
        )

    def is_occupied(self, map_index: Tensor, points: Tensor, *, inflated: bool = False) -> Tensor:
        """Whether ``points`` ``(B, ..., 2)`` lie in an occupied (or inflated) cell; True off the map."""
        field = self.inflated if inflated else self.occupied
        return self.lookup(field, map_index, points, True)
