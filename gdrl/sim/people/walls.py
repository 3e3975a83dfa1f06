"""How far a person is from the walls, exactly: the distance from a point to the nearest occupied
cell's square within a window of cells round it, and the direction away from that square.

The grid's ``clearance`` (:mod:`gdrl.sim.grid`) bounds the gap from below for any point of a
cell, up to a cell's diagonal short of it (0.28 m at 0.2 m cells): safe for the LiDAR's march,
too short for people in doorways. ORCA's people walked by it, less a diagonal more, and 73% of
them got through a 0.85-1.2 m door within 30 s; by the exact gap, 99%
(``benchmarks/passages.py``). Here the occupied squares within ``WINDOW`` cells of a person's
cell are measured exactly, so a door's jambs are where they are; beyond the window the gap is
at least ``WINDOW`` cells, and the clearance (or that) is used with the distance field's
normal. The ORCA people walk by it (:mod:`gdrl.sim.people.orca`, its kernel); the force models
keep the clearance.
"""

from __future__ import annotations

import torch
from torch import Tensor

__all__ = ["WINDOW", "wall_gaps"]

WINDOW = 3  # [cells] each side of a person's cell searched exactly (0.6 m at 0.2 m cells)


def wall_gaps(
    grids, map_index: Tensor, points: Tensor, normal: Tensor | None = None
) -> tuple[Tensor, Tensor | None]:
    """The gap [m] from ``points`` ``(B, N, 2)`` to the nearest wall ``(B, N)`` (0 inside one;
    off the map counts as wall) and the unit direction away from it ``(B, N, 2)``: ``normal``
    ``(K, H, W, 2)``, the distance field's gradient, where no wall is within the window or the
    point is inside one (no direction without ``normal``). ``map_index`` ``(B,)``."""
    res = grids.resolution
    h, w = grids.shape
    offsets = torch.arange(-WINDOW, WINDOW + 1, device=points.device)
    d_row, d_col = torch.meshgrid(offsets, offsets, indexing="ij")
    cells = torch.floor(grids.cell_coordinates(points)).long()  # (B, N, 2): col, row
    col = cells[..., :1] + d_col.reshape(-1)  # (B, N, M)
    row = cells[..., 1:] + d_row.reshape(-1)
    inside = (col >= 0) & (col < w) & (row >= 0) & (row < h)
    base = map_index.view(-1, 1, 1) * (h * w)
    flat = base + row.clamp(0, h - 1) * w + col.clamp(0, w - 1)
    wall = grids.occupied.reshape(-1)[flat] | ~inside  # (B, N, M)
    ox, oy = grids.origin[0], grids.origin[1]
    low = torch.stack((ox + col * res, oy + row * res), dim=-1)  # each square's lowest corner
    nearest = torch.minimum(torch.maximum(points.unsqueeze(2), low), low + res)
    away = points.unsqueeze(2) - nearest  # (B, N, M, 2)
    gap = away.norm(dim=-1).masked_fill(~wall, torch.inf)
    best, which = gap.min(dim=-1)
    direction = away.gather(2, which[..., None, None].expand(-1, -1, 1, 2))[:, :, 0]
    found = torch.isfinite(best)
    clearance = _nearest_cell(grids, grids.clearance, map_index, points)
    far = torch.maximum(clearance, torch.as_tensor(WINDOW * res, device=points.device))
    gap = torch.where(found, best, far)
    if normal is None:
        return gap, None
    field = _nearest_cell(grids, normal, map_index, points)
    unit = direction / best.clamp_min(1e-9).unsqueeze(-1)
    use_field = (~found | (best <= 0)).unsqueeze(-1)
    return gap, torch.where(use_field, field, unit)


def _nearest_cell(grids, field: Tensor, map_index: Tensor, points: Tensor) -> Tensor:
    """``field`` ``(K, H, W, ...)`` at the cells of ``points``; 0 off the map."""
    index, inside = grids.flat_index(map_index, points)
    values = field.reshape(-1, *field.shape[3:])[index]
    inside = inside.view(*inside.shape, *([1] * (values.dim() - inside.dim())))
    return torch.where(inside, values, torch.zeros_like(values))
