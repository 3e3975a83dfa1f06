"""The exact gap from a person to the walls (:func:`gdrl.sim.people.walls.wall_gaps`), one
point at a time, for the ORCA walk (:mod:`gdrl.sim.kernels.orca`)."""

from __future__ import annotations

import math

from numba import float32
from numba.extending import register_jitable

from gdrl.sim.kernels.rays import cell

WINDOW = 3  # as gdrl.sim.people.walls.WINDOW


@register_jitable
def wall_gap(x, y, base, width, height, origin, fields):
    """``(gap, normal x, normal y)`` at ``(x, y)`` of the map whose cells start at ``base`` in
    ``fields`` (:func:`gdrl.sim.kernels.walk_fields`: distance, normal, clearance); ``origin`` =
    (x, y, resolution). A cell is a wall where its distance is 0, or off the map."""
    ox, oy, res = origin[0], origin[1], origin[2]
    col, row = cell((x - ox) / res, True, width), cell((y - oy) / res, True, height)
    best, ax, ay = float32(math.inf), float32(0.0), float32(0.0)
    for dr in range(-WINDOW, WINDOW + 1):  # the window's (2 WINDOW + 1)^2 cells
        r = row + dr
        for dc in range(-WINDOW, WINDOW + 1):
            c = col + dc
            if 0 <= c < width and 0 <= r < height and fields[base + r * width + c, 0] > 0:
                continue
            lx, ly = ox + float32(c) * res, oy + float32(r) * res
            dx = x - min(max(x, lx), lx + res)
            dy = y - min(max(y, ly), ly + res)
            gap = math.sqrt(dx * dx + dy * dy)
            if gap < best:
                best, ax, ay = gap, dx, dy
    inside = 0 <= col < width and 0 <= row < height
    here = base + row * width + col
    if best < math.inf and best > 0:
        return float32(best), ax / best, ay / best
    nx = fields[here, 1] if inside else float32(0.0)
    ny = fields[here, 2] if inside else float32(0.0)
    if best < math.inf:  # inside a wall
        return float32(0.0), nx, ny
    clearance = fields[here, 3] if inside else float32(0.0)
    return max(clearance, float32(WINDOW) * res), nx, ny
