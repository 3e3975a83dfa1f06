"""Collision checks of the robot's rectangle, the follower's disc and the cane against a grid.

Each body is represented by sample points laid on a lattice no coarser than half a cell (the
rectangle's edges and interior, the disc's area, the cane's segment). Any occupied cell that
overlaps a body by more than half a cell in both directions contains a sample point, so the check
is exact to half a cell; the points are placed once and moved rigidly, so a check is a single
gather over all worlds.

No tunnelling: the environment refuses a step length ``v_max * dt`` larger than half the smallest
body extent, so between two checks no body can cross a whole obstacle cell without being caught
(the obstacle would have to be thinner than the step, and cells are no thinner than ``resolution``).
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from gdrl.sim.grid import GridStack

__all__ = [
    "collides",
    "disc_points",
    "rectangle_points",
    "segment_points",
    "transform_points",
]


def _count(extent: float, spacing: float) -> int:
    return max(2, math.ceil(extent / spacing) + 1)


def rectangle_points(length: float, width: float, spacing: float) -> Tensor:
    """Sample points ``(N, 2)`` of a ``length x width`` rectangle centred at 0, long side along x."""
    if length <= 0 or width <= 0:
        raise ValueError(f"rectangle needs length, width > 0 [m], got {length} x {width}")
    xs = torch.linspace(-length / 2, length / 2, _count(length, spacing))
    ys = torch.linspace(-width / 2, width / 2, _count(width, spacing))
    return torch.cartesian_prod(xs, ys)


def disc_points(radius: float, spacing: float) -> Tensor:
    """Sample points ``(N, 2)`` of a disc of ``radius`` centred at 0: a lattice clipped to the disc plus its rim."""
    if radius <= 0:
        raise ValueError(f"disc radius must be > 0 [m], got {radius}")
    n = _count(2 * radius, spacing)
    axis = torch.linspace(-radius, radius, n)
    lattice = torch.cartesian_prod(axis, axis)
    lattice = lattice[lattice.norm(dim=-1) <= radius]
    rim_count = max(8, math.ceil(2 * math.pi * radius / spacing))
    rim_angles = torch.arange(rim_count) * (2 * math.pi / rim_count)
    rim = radius * torch.stack((torch.cos(rim_angles), torch.sin(rim_angles)), dim=-1)
    return torch.cat((lattice, rim))


def segment_points(length: float, spacing: float) -> Tensor:
    """Sample points ``(N, 2)`` of the segment from 0 to ``(-length, 0)`` (a cane pointing back)."""
    xs = torch.linspace(0.0, -length, _count(length, spacing))
    return torch.stack((xs, torch.zeros_like(xs)), dim=-1)


def transform_points(points: Tensor, poses: Tensor) -> Tensor:
    """Body-frame ``points`` ``(N, 2)`` placed at ``poses`` ``(B, 3)``: ``(B, N, 2)`` in the world."""
    cos = torch.cos(poses[:, 2:3])
    sin = torch.sin(poses[:, 2:3])
    px, py = points[:, 0], points[:, 1]
    x = poses[:, 0:1] + cos * px - sin * py
    y = poses[:, 1:2] + sin * px + cos * py
    return torch.stack((x, y), dim=-1)


def collides(
    grids: GridStack, map_index: Tensor, points: Tensor, *, inflated: bool = False
) -> Tensor:
    """Whether any of the world ``points`` ``(B, N, 2)`` is in an occupied cell: ``(B,)`` bool."""
    return grids.is_occupied(map_index, points, inflated=inflated).any(dim=-1)
