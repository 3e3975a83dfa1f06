"""The CPU kernel: numba ``njit``, cached on disk, a ``prange`` over pairs of rays.

A ray's march is one chain of dependent operations (position, cell, gather, step: about 75
cycles an iteration), so a core marching one ray at a time waits on it. Two rays marched side by
side give the core two independent chains to interleave: 1.5x faster, measured, where four or
eight rays gave no more (``docs/performance.md``).
"""

from __future__ import annotations

from numba import float32, njit, prange
from numba.extending import register_jitable

from gdrl.sim.kernels.bodies import body_contact
from gdrl.sim.kernels.crowd import nearest_gap, walk_world
from gdrl.sim.kernels.raster import render_world
from gdrl.sim.kernels.rays import axis, disc_hit, march_step


def _cast(
    field, bases, row_stride, width, height, starts, dx, dy, per_world, t_max, max_iterations,
    origins, resolution, centres, radii, max_range, ranges, converged,
):  # fmt: skip
    n = dx.shape[0]
    for pair in prange((n + 1) // 2):
        a = 2 * pair
        b = min(a + 1, n - 1)  # an odd count marches its last ray twice
        wa, wb = a // per_world, b // per_world
        ta, tb = _march_pair(
            field, bases, row_stride, width, height, starts, dx, dy, t_max, max_iterations,
            a, b, wa, wb, converged,
        )  # fmt: skip
        for ray, world, t in ((a, wa, ta), (b, wb, tb)):
            distance = t * resolution
            if centres.shape[1] > 0:
                hit = disc_hit(
                    origins[world, 0], origins[world, 1], dx[ray], dy[ray], centres, radii,
                    world, max_range,
                )  # fmt: skip
                distance = min(distance, hit)
            ranges[ray] = distance


@register_jitable
def _march_pair(
    field, bases, row_stride, width, height, starts, dx, dy, t_max, max_iterations, a, b, wa, wb,
    converged,
):  # fmt: skip
    """Rays ``a`` and ``b`` (of worlds ``wa``, ``wb``) marched in lockstep; writes their
    finished flags and returns their distances [cells], clamped to ``t_max``."""
    xa, ya, xb, yb = axis(dx[a]), axis(dy[a]), axis(dx[b]), axis(dy[b])
    ta = tb = float32(0.0)
    fa = fb = False
    for _ in range(max_iterations):
        ta, fa = march_step(
            field, bases[wa], row_stride, width, height, starts[wa, 0], starts[wa, 1],
            dx[a], dy[a], xa, ya, ta, t_max,
        )  # fmt: skip
        tb, fb = march_step(
            field, bases[wb], row_stride, width, height, starts[wb, 0], starts[wb, 1],
            dx[b], dy[b], xb, yb, tb, t_max,
        )  # fmt: skip
        if fa & fb:
            break
    if not fa:  # the budget is spent: does the ray stand where it stops?
        _, fa = march_step(
            field, bases[wa], row_stride, width, height, starts[wa, 0], starts[wa, 1],
            dx[a], dy[a], xa, ya, ta, t_max,
        )  # fmt: skip
    if not fb:
        _, fb = march_step(
            field, bases[wb], row_stride, width, height, starts[wb, 0], starts[wb, 1],
            dx[b], dy[b], xb, yb, tb, t_max,
        )  # fmt: skip
    converged[a] = fa
    converged[b] = fb
    return min(ta, t_max), min(tb, t_max)


def _contacts(
    robot_points, follower_points, cane_points, robot, follower, cane, occupied, inflated, bases,
    width, height, origin_x, origin_y, resolution, out,
):  # fmt: skip
    """Per world ``b``: ``out[b]`` = (robot hit, follower hit, robot in margin, follower in
    margin); poses ``(B, 4)`` = ``(x, y, cos, sin)``; the cane (if it has points) counts as the
    follower."""
    for b in prange(bases.shape[0]):
        grid = (occupied, inflated, bases[b], width, height, origin_x, origin_y, resolution)
        r_hit, r_margin = body_contact(
            robot_points, robot[b, 0], robot[b, 1], robot[b, 2], robot[b, 3], *grid
        )
        f_hit, f_margin = body_contact(
            follower_points, follower[b, 0], follower[b, 1], follower[b, 2], follower[b, 3], *grid
        )
        if cane_points.shape[0] > 0 and not f_hit:
            c_hit, c_margin = body_contact(
                cane_points, cane[b, 0], cane[b, 1], cane[b, 2], cane[b, 3], *grid
            )
            f_hit, f_margin = c_hit, f_margin | c_margin
        out[b, 0] = r_hit
        out[b, 1] = f_hit
        out[b, 2] = r_margin
        out[b, 3] = f_margin


# Two builds of the same loop: threads pay off from a few thousand rays; below that the serial
# one avoids waking the thread pool (tens of microseconds, more than a one-world scan).
cast_parallel = njit(parallel=True, cache=True, nogil=True, boundscheck=False)(_cast)
cast_serial = njit(cache=True, nogil=True, boundscheck=False)(_cast)
contacts_parallel = njit(parallel=True, cache=True, nogil=True, boundscheck=False)(_contacts)
contacts_serial = njit(cache=True, nogil=True, boundscheck=False)(_contacts)


def _render(
    image, ranges, distance, nearest_beam, pixel, max_range, follower, target, pedestrians,
    follower_kernel, target_kernel, pedestrian_kernel, size, values,
):  # fmt: skip
    for b in prange(image.shape[0]):
        render_world(
            image, b, ranges, distance, nearest_beam, pixel, max_range, follower, target,
            pedestrians, follower_kernel, target_kernel, pedestrian_kernel, size, values,
        )  # fmt: skip


render_parallel = njit(parallel=True, cache=True, nogil=True, boundscheck=False)(_render)
render_serial = njit(cache=True, nogil=True, boundscheck=False)(_render)


def _walk(
    position, velocity, goal, speed, radius, others, distance, normal, clearance, bases, width,
    height, origin_x, origin_y, resolution, dt, substeps, p, scratch,
):  # fmt: skip
    for b in prange(position.shape[0]):
        walk_world(
            b, position, velocity, goal, speed, radius, others, distance, normal, clearance,
            bases[b], width, height, origin_x, origin_y, resolution, dt, substeps, p, scratch,
        )  # fmt: skip


walk_parallel = njit(parallel=True, cache=True, nogil=True, boundscheck=False)(_walk)
walk_serial = njit(cache=True, nogil=True, boundscheck=False)(_walk)


def _gaps(points, centres, radii, out):
    for b in prange(points.shape[0]):
        out[b] = nearest_gap(points, b, centres, radii)


gaps_parallel = njit(parallel=True, cache=True, nogil=True, boundscheck=False)(_gaps)
gaps_serial = njit(cache=True, nogil=True, boundscheck=False)(_gaps)
