"""The paper's "situation assessment" image: an egocentric raster of a LiDAR scan, follower and target.

The robot sits at the image centre, heading up (row 0 is ahead, column 0 is to the left). Each
pixel takes the beam nearest to its bearing and compares its distance with that beam's range:

====================  ======  ===================================================
 what                 value   where
====================  ======  ===================================================
 unseen               0       behind the LiDAR's hit, or beyond its range
 free                 64      in front of the hit
 follower             128     within ``follower_radius`` of the sensed follower
 target               192     within ``target_radius`` of the local target (clamped to the border)
 obstacle             255     on the hit, within one pixel
====================  ======  ===================================================

Everything per pixel is a constant of the image (polar coordinates, nearest beam), precomputed
once, so a frame is a gather and a few comparisons per pixel for all worlds together.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

__all__ = ["EgocentricRaster"]

UNSEEN, FREE, FOLLOWER, TARGET, OBSTACLE = 0, 64, 128, 192, 255


class EgocentricRaster:
    """Renders ``(B, 1, size, size)`` uint8 frames covering ``extent`` x ``extent`` metres."""

    def __init__(
        self,
        *,
        size: int = 64,
        extent: float = 12.8,
        num_beams: int,
        max_range: float,
        follower_radius: float = 0.25,
        target_radius: float = 0.3,
        device: torch.device | str = "cpu",
    ) -> None:
        if size < 8:
            raise ValueError(f"frame_size must be >= 8 [px], got {size}")
        if not extent > 0:
            raise ValueError(f"frame_extent must be > 0 [m], got {extent}")
        self.size = size
        self.pixel = extent / size  # [m]
        self.max_range = max_range
        self.follower_radius = max(follower_radius, self.pixel)
        self.target_radius = max(target_radius, self.pixel)
        half = extent / 2
        centres = (torch.arange(size, device=device, dtype=torch.float32) + 0.5) * self.pixel
        ahead = (half - centres).view(size, 1).expand(size, size)  # row -> forward
        left = (half - centres).view(1, size).expand(size, size)  # column -> left
        self.ahead = ahead.reshape(-1)
        self.left = left.reshape(-1)
        self.distance = torch.hypot(self.ahead, self.left)
        bearing = torch.remainder(torch.atan2(self.left, self.ahead), 2 * math.pi)
        self.nearest_beam = torch.round(bearing / (2 * math.pi / num_beams)).long() % num_beams
        self.half = half

    def render(self, lidar_ranges: Tensor, follower_xy: Tensor, target_xy: Tensor) -> Tensor:
        """Frames from ranges ``(B, R)`` [m] and robot-frame follower and target ``(B, 2)`` [m]."""
        batch = lidar_ranges.shape[0]
        ranges = lidar_ranges[:, self.nearest_beam]  # (B, P)
        d = self.distance
        image = torch.where(d < ranges, FREE, UNSEEN)
        hit = ((d - ranges).abs() <= self.pixel) & (ranges < self.max_range)
        # Targets beyond the frame are drawn on its border, in their direction.
        limit = self.half - self.pixel
        farthest = target_xy.abs().amax(dim=-1, keepdim=True).clamp_min(1e-6)
        target = target_xy * (limit / farthest).clamp(max=1.0)
        for xy, radius, value in (
            (follower_xy, self.follower_radius, FOLLOWER),
            (target, self.target_radius, TARGET),
        ):
            dx = self.ahead - xy[:, 0:1]
            dy = self.left - xy[:, 1:2]
            image = torch.where(dx * dx + dy * dy <= radius * radius, value, image)
        image = torch.where(hit, OBSTACLE, image)
        return image.to(torch.uint8).view(batch, 1, self.size, self.size)
