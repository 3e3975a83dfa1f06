"""Body-point collision and margin lookups, one world at a time, written once.

As :meth:`gdrl.sim.robot.GuidePair.contacts`: each body's sample points are placed at its pose
(the same float32 operations as :func:`gdrl.sim.collision.transform_points`), their cells read
from the occupied and the inflated grid, and a point off the map counts as both. The inflated grid
holds the occupied one, so a body's scan stops at its first occupied point.
"""

from __future__ import annotations

from numba.extending import register_jitable

from gdrl.sim.kernels.rays import cell


@register_jitable
def body_contact(
    points, x, y, cos, sin, occupied, inflated, base, width, height, origin_x, origin_y,
    resolution,
):  # fmt: skip
    """``(hit, in_margin)`` of the body-frame ``points`` ``(N, 2)`` placed at ``(x, y)`` with
    heading ``(cos, sin)``, on the map whose cell (0, 0) is at flat index ``base``."""
    margin = False
    for n in range(points.shape[0]):
        px = points[n, 0]
        py = points[n, 1]
        wx = x + cos * px - sin * py
        wy = y + sin * px + cos * py
        col = cell((wx - origin_x) / resolution, True, width)
        row = cell((wy - origin_y) / resolution, True, height)
        if col < 0 or col >= width or row < 0 or row >= height:
            return True, True
        index = base + row * width + col
        margin = margin | inflated[index]
        if occupied[index]:
            return True, True
    return False, margin
