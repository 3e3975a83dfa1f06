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
 pedestrian           224     within ``pedestrian_radius`` of a pedestrian (worlds with them)
 obstacle             255     on the hit, within one pixel
====================  ======  ===================================================

Everything per pixel is a constant of the image (polar coordinates, nearest beam), precomputed
once, so a frame is a gather and a few comparisons per pixel for all worlds together. On the CPU
numba's kernel (:func:`gdrl.sim.kernels.render`) draws the same frame by default; this tensor
code is its reference (``backend="torch"``).
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from gdrl.sim import kernels

__all__ = ["EgocentricRaster"]

UNSEEN, FREE, FOLLOWER, TARGET, PEDESTRIAN, OBSTACLE = 0, 64, 128, 192, 224, 255


def _disc_offsets(radius_px: float) -> Tensor:
    """Integer pixel offsets ``(N, 2)`` (row, col) of a disc of ``radius_px`` around a pixel."""
    r = max(math.ceil(radius_px), 0)
    axis = torch.arange(-r, r + 1)
    offsets = torch.cartesian_prod(axis, axis)
    return offsets[(offsets.float().norm(dim=-1) <= max(radius_px, 0.5))]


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
        pedestrian_radius: float = 0.3,
        device: torch.device | str = "cpu",
        backend: str = "auto",
    ) -> None:
        if size < 8:
            raise ValueError(f"frame_size must be >= 8 [px], got {size}")
        if not extent > 0:
            raise ValueError(f"frame_extent must be > 0 [m], got {extent}")
        self.size = size
        self.kernel = kernels.on_cpu(backend, device)
        self.pixel = extent / size  # [m]
        self.max_range = max_range
        self.half = extent / 2
        centres = (torch.arange(size, device=device, dtype=torch.float32) + 0.5) * self.pixel
        ahead = (self.half - centres).view(size, 1).expand(size, size)  # row -> forward
        left = (self.half - centres).view(1, size).expand(size, size)  # column -> left
        self.distance = torch.hypot(ahead, left).reshape(-1)
        bearing = torch.remainder(torch.atan2(left, ahead), 2 * math.pi).reshape(-1)
        self.nearest_beam = torch.round(bearing / (2 * math.pi / num_beams)).long() % num_beams
        # The follower and target are small discs: stamped as pixel kernels, not tested per pixel.
        self.follower_kernel = _disc_offsets(follower_radius / self.pixel).to(device)
        self.target_kernel = _disc_offsets(target_radius / self.pixel).to(device)
        self.pedestrian_kernel = _disc_offsets(pedestrian_radius / self.pixel).to(device)

    def _pixel_of(self, xy: Tensor) -> Tensor:
        """Robot-frame points ``(B, [M,] 2)`` [m] to (row, col) of the pixel holding them."""
        row = torch.floor((self.half - xy[..., 0]) / self.pixel)
        col = torch.floor((self.half - xy[..., 1]) / self.pixel)
        return torch.stack((row, col), dim=-1).long()

    def _stamp(self, image: Tensor, centre: Tensor, kernel: Tensor, value: int) -> None:
        """Writes ``value`` on the pixels of ``kernel`` around ``centre`` ``(B, 2)`` (or each of
        ``(B, M, 2)``), clipped to the image: ``image`` is ``(B, P + 1)``, and pixels off the
        image are written to its last column, which is no pixel."""
        pixels = (centre.unsqueeze(-2) + kernel).reshape(centre.shape[0], -1, 2)  # (B, N, 2)
        inside = ((pixels >= 0) & (pixels < self.size)).all(dim=-1)
        flat = torch.where(inside, pixels[..., 0] * self.size + pixels[..., 1], self.size**2)
        image.scatter_(1, flat, value)

    def render(
        self,
        lidar_ranges: Tensor,
        follower_xy: Tensor,
        target_xy: Tensor,
        pedestrians_xy: Tensor | None = None,
    ) -> Tensor:
        """Frames from ranges ``(B, R)`` [m], robot-frame follower and target ``(B, 2)`` [m] and
        pedestrians ``(B, N, 2)`` [m]."""
        batch = lidar_ranges.shape[0]
        # Targets beyond the frame are drawn on its border, in their direction.
        limit = self.half - self.pixel
        farthest = target_xy.abs().amax(dim=-1, keepdim=True).clamp_min(1e-6)
        target = self._pixel_of(target_xy * (limit / farthest).clamp(max=1.0))
        follower = self._pixel_of(follower_xy)
        pedestrians = None
        if pedestrians_xy is not None and pedestrians_xy.shape[1]:
            pedestrians = self._pixel_of(pedestrians_xy)
        if self.kernel:
            image = kernels.render(self, lidar_ranges, follower, target, pedestrians)
            return image.view(batch, 1, self.size, self.size)
        per_pixel = lidar_ranges[:, self.nearest_beam]  # (B, P)
        padded = (self.distance < per_pixel).to(torch.uint8).mul_(FREE)
        padded = torch.nn.functional.pad(padded, (0, 1))  # the column for pixels off the image
        image = padded[:, :-1]  # a view: what is drawn on either is drawn on both
        # a beam that saw nothing within range marks no obstacle pixel
        hit = ((per_pixel - self.distance).abs_() <= self.pixel) & (per_pixel < self.max_range)
        self._stamp(padded, follower, self.follower_kernel, FOLLOWER)
        self._stamp(padded, target, self.target_kernel, TARGET)
        image.masked_fill_(hit, OBSTACLE)
        if pedestrians is not None:
            self._stamp(padded, pedestrians, self.pedestrian_kernel, PEDESTRIAN)
        return image.reshape(batch, 1, self.size, self.size)
