"""The LiDAR's ray march and its ray-disc hits, written once for every target.

The functions here are plain Python on scalars and arrays, marked ``register_jitable``: they stay
callable from Python, and a numba kernel that calls them compiles them for its own target, the
CPU (:mod:`gdrl.sim.kernels.cpu`) or CUDA (:mod:`gdrl.sim.kernels.cuda`). They follow
:func:`gdrl.sim.lidar.cast_rays`, the tensor reference, step for step and in float32: a ray takes
the larger of "to the next cell boundary" and "the cell's clearance" until it stands in an
obstacle cell, passes ``t_max`` or has made ``max_iterations`` steps. Marching a ray to its end in
registers removes the reference's memory traffic (about 15 tensor ops over all live rays per
iteration) and its per-op overhead.
"""

from __future__ import annotations

import math

from numba import float32, int32, int64
from numba.extending import register_jitable

EPS_CELLS = 1e-4  # as gdrl.sim.lidar: nudge past a cell boundary so the floor lands in the next


@register_jitable
def axis(direction):
    """Per-ray constants of one axis: ``(positive, offset, inverse)`` as in the reference (a zero
    component counts as positive)."""
    positive = direction >= 0
    offset = float32(1.0) if positive else float32(0.0)
    return positive, offset, inverse(direction)


@register_jitable
def cell(position, positive, high):
    """The cell a ray is in; on a boundary, the one it enters (the DDA convention), in
    ``[-1, high]``. Floor and ceil by truncation and a float32 comparison: numba's ``math.floor``
    is a library call, and comparing with an int64 would widen to float64."""
    whole = int64(position)
    exact = float32(whole)
    index = whole - int64(position < exact) if positive else whole + int64(position > exact) - 1
    return min(max(index, -1), high)


@register_jitable
def inverse(direction):
    """``1 / direction`` as the reference bounds it away from zero: positive for a direction
    ``>= 0`` (a zero component counts as positive), negative otherwise."""
    if direction >= 0:
        return float32(1.0) / max(direction, float32(1e-12))
    return float32(1.0) / min(direction, float32(-1e-12))


@register_jitable
def cell_of(position, offset, high):
    """:func:`cell` in float32 arithmetic alone (a float32 ``(-1..high)``), as a vector unit
    runs it: AVX2 converts float32 to int32 in a lane, not to int64. ``offset`` is 1 for a
    positive direction, 0 for a negative one. The position is clamped first, so a NaN or a
    position far off the map lands on the ring of obstacle cells around it."""
    low = float32(-2.0)
    position = position if position > low else low  # NaN > low is false: NaN lands on low
    position = position if position < high + float32(2.0) else high + float32(2.0)
    whole = float32(int32(position))  # truncation, exact in float32 below 2**24
    one = float32(1.0)
    if offset > 0:
        index = whole - float32(position < whole)
    else:
        index = whole + float32(position > whole) - one
    return min(max(index, -one), high)


@register_jitable
def locate(sx, sy, dx, dy, ox, ix, oy, iy, t, width, height, row_stride):
    """Where a ray at ``t`` [cells] stands: ``(flat index of its cell from the map's cell (0, 0),
    distance to its cell's next x boundary, to its next y boundary)`` [cells]; ``o*``, ``i*``
    the axes' offsets and inverses (:func:`axis`). All in float32 and int32 (an int ``width``
    would widen the arithmetic to float64, an int64 index the vector lanes)."""
    x = sx + dx * t
    y = sy + dy * t
    cx = cell_of(x, ox, float32(width))
    cy = cell_of(y, oy, float32(height))
    index = int32(int32(cy) * int32(row_stride) + int32(cx))
    return index, (cx + ox - x) * ix, (cy + oy - y) * iy


@register_jitable
def advance(t, value, to_x, to_y, t_max):
    """The step of a ray at ``t`` in a cell of clearance ``value`` [cells] (negative: an obstacle
    or off the map), ``to_x`` and ``to_y`` from its cell's boundaries: ``(next t, finished)``.
    The larger of "to the next boundary" and "the clearance"; a finished ray stays."""
    finished = (value < 0) | (t >= t_max)
    step = max(min(to_x, to_y) + float32(EPS_CELLS), value)
    return (t if finished else t + step), finished


@register_jitable
def march_step(field, base, row_stride, width, height, sx, sy, dx, dy, x_axis, y_axis, t, t_max):
    """One step of a ray at ``t`` [cells]: ``(next t, finished)``; a finished ray stays.
    ``x_axis``, ``y_axis``: :func:`axis` of ``dx``, ``dy``."""
    _, ox, ix = x_axis
    _, oy, iy = y_axis
    index, to_x, to_y = locate(sx, sy, dx, dy, ox, ix, oy, iy, t, width, height, row_stride)
    return advance(t, field[base + index], to_x, to_y, t_max)


@register_jitable
def march_ray(field, base, row_stride, width, height, sx, sy, dx, dy, t_max, max_iterations):
    """Distance in cells from ``(sx, sy)`` (cell coordinates) along ``(dx, dy)`` to the first
    obstacle cell of the padded clearance ``field`` (flat, the map's cell (0, 0) at ``base``),
    clamped to ``t_max``, and whether the ray finished within ``max_iterations`` steps."""
    x_axis = axis(dx)
    y_axis = axis(dy)
    t = float32(0.0)
    finished = False
    for _ in range(max_iterations):
        t, finished = march_step(
            field, base, row_stride, width, height, sx, sy, dx, dy, x_axis, y_axis, t, t_max
        )
        if finished:
            break
    if not finished:  # the budget is spent: is the ray where it stops?
        _, finished = march_step(
            field, base, row_stride, width, height, sx, sy, dx, dy, x_axis, y_axis, t, t_max
        )
    return min(t, t_max), finished


@register_jitable
def disc_hit(x, y, dx, dy, centres, radii, world, max_range):
    """Distance [m] from ``(x, y)`` along ``(dx, dy)`` to the first disc of ``world``
    (``centres`` ``(B, N, 2)``, ``radii`` ``(B, N)`` [m]); ``max_range`` if none is ahead, 0 from
    inside one. As :func:`gdrl.sim.crowd.ray_disc_ranges`."""
    best = max_range
    for n in range(centres.shape[1]):
        ox = centres[world, n, 0] - x
        oy = centres[world, n, 1] - y
        r = radii[world, n]
        along = dx * ox + dy * oy
        squared = ox * ox + oy * oy
        gap = squared - along * along
        if squared <= r * r:  # |offset| <= r without its square root
            best = float32(0.0)
        elif gap <= r * r and along + r >= 0:  # the second test only skips discs behind
            half_chord = float32(math.sqrt(max(r * r - gap, float32(0.0))))
            if along + half_chord >= 0:
                best = min(best, max(along - half_chord, float32(0.0)))
    return min(best, max_range)
