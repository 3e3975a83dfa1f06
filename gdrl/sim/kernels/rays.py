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

from numba import float32, int64
from numba.extending import register_jitable

EPS_CELLS = 1e-4  # as gdrl.sim.lidar: nudge past a cell boundary so the floor lands in the next


@register_jitable
def axis(direction):
    """Per-ray constants of one axis: ``(positive, offset, inverse)`` as in the reference (a zero
    component counts as positive)."""
    positive = direction >= 0
    offset = float32(1.0) if positive else float32(0.0)
    bounded = max(direction, float32(1e-12)) if positive else min(direction, float32(-1e-12))
    return positive, offset, float32(1.0) / bounded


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
def march_step(field, base, row_stride, width, height, sx, sy, dx, dy, x_axis, y_axis, t, t_max):
    """One step of a ray at ``t`` [cells]: ``(next t, finished)``; a finished ray stays."""
    px, ox, ix = x_axis
    py, oy, iy = y_axis
    x = sx + dx * t
    y = sy + dy * t
    cx = cell(x, px, width)
    cy = cell(y, py, height)
    value = field[base + cy * row_stride + cx]
    finished = (value < 0) | (t >= t_max)
    to_boundary = min((float32(cx) + ox - x) * ix, (float32(cy) + oy - y) * iy)
    step = max(to_boundary + float32(EPS_CELLS), value)
    return (t if finished else t + step), finished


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
