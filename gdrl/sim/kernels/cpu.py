"""The CPU kernels: numba ``njit``, cached on disk, a ``prange`` over chunks of rays or worlds.

A ray's march is one chain of dependent operations (position, cell, gather, step: about 75
cycles an iteration), so a core that marches one ray to its end waits on that chain. The march
here goes the other way round, as the tensor reference does: each sweep moves every ray of a
chunk one step, so consecutive rays of a sweep are independent and the core overlaps them (1.9x
faster than two rays marched side by side, themselves 1.5x faster than one ray at a time,
``docs/performance.md``). The first ``DENSE_SWEEPS`` sweeps visit every ray of the chunk (a
finished ray stays where it is, so visiting it again changes nothing); after them the finished
rays (about half) are dropped and the sweeps go on over a list of the live ones. The per-ray
constants are laid out once per chunk, so a sweep reads no world index and divides nothing. A
chunk's state (512 rays) stays in the first-level cache.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange
from numba.extending import register_jitable

from gdrl.sim.kernels.bodies import body_contact
from gdrl.sim.kernels.crowd import pair_gaps, walk_world
from gdrl.sim.kernels.pair import pair_step
from gdrl.sim.kernels.raster import draw_pixels, draw_stamps
from gdrl.sim.kernels.rays import axis, disc_hit, march_step

CHUNK = 512  # rays per sweep
# sweeps over every ray of a chunk before the finished ones are dropped (of 0, 2, 4, 6 and 8 in
# benchmarks/march.py, the fastest or tied with 8)
DENSE_SWEEPS = 6


def _cast(
    field, bases, row_stride, width, height, starts, dx, dy, per_world, t_max, max_iterations,
    origins, resolution, centres, radii, max_range, ranges, converged, dense_sweeps,
):  # fmt: skip
    n = dx.shape[0]
    for chunk in prange((n + CHUNK - 1) // CHUNK):
        lo, hi = chunk * CHUNK, min(chunk * CHUNK + CHUNK, n)
        t = _sweep(
            field, bases, row_stride, width, height, starts, dx, dy, per_world, t_max,
            max_iterations, lo, hi, converged, dense_sweeps,
        )  # fmt: skip
        for ray in range(lo, hi):
            distance = t[ray - lo] * resolution
            if centres.shape[1] > 0:
                world = ray // per_world
                hit = disc_hit(
                    origins[world, 0], origins[world, 1], dx[ray], dy[ray], centres, radii,
                    world, max_range,
                )  # fmt: skip
                distance = min(distance, hit)
            ranges[ray] = distance


@register_jitable
def _sweep(
    field, bases, row_stride, width, height, starts, dx, dy, per_world, t_max, max_iterations,
    lo, hi, converged, dense_sweeps,
):  # fmt: skip
    """Rays ``lo`` to ``hi`` marched sweep by sweep, the first ``dense_sweeps`` over all of them:
    their distances [cells], clamped to ``t_max``; their finished flags into ``converged``."""
    m = hi - lo
    t = np.zeros(m, dtype=np.float32)
    rays, base = _chunk_rays(bases, starts, dx, dy, per_world, lo, hi)
    finished = np.zeros(m, dtype=np.bool_)
    dense = min(dense_sweeps, max_iterations)
    for _ in range(dense):
        for j in range(m):
            t[j], finished[j] = _step(field, row_stride, width, height, rays, base, j, t[j], t_max)
    live = np.empty(m, dtype=np.int64)
    count = 0
    for j in range(m):
        if not finished[j]:
            live[count] = j
            count += 1
    for sweep in range(dense, max_iterations + 1):
        kept = 0
        for k in range(count):
            j = live[k]
            ahead, done = _step(field, row_stride, width, height, rays, base, j, t[j], t_max)
            if done or sweep == max_iterations:  # the last sweep only looks
                finished[j] = done
                continue
            t[j] = ahead
            live[kept] = j
            kept += 1
        count = kept
        if count == 0:
            break
    for j in range(m):
        converged[lo + j] = finished[j]
        t[j] = min(t[j], t_max)
    return t


@register_jitable
def _chunk_rays(bases, starts, dx, dy, per_world, lo, hi):
    """Per-ray constants of rays ``lo`` to ``hi``: ``(8, m)`` start x and y, direction x and y,
    the axes' offsets and inverses; ``(m,)`` the map's base index. The sweeps read them with no
    division by ``per_world`` (a 64-bit division is tens of cycles)."""
    rays = np.empty((8, hi - lo), dtype=np.float32)
    base = np.empty(hi - lo, dtype=np.int64)
    for j in range(hi - lo):
        ray = lo + j
        world = ray // per_world
        rays[0, j], rays[1, j] = starts[world, 0], starts[world, 1]
        rays[2, j], rays[3, j] = dx[ray], dy[ray]
        _, rays[4, j], rays[5, j] = axis(dx[ray])
        _, rays[6, j], rays[7, j] = axis(dy[ray])
        base[j] = bases[world]
    return rays, base


@register_jitable
def _step(field, row_stride, width, height, rays, base, j, t, t_max):
    """:func:`march_step` of ray ``j`` of a chunk's ``rays``: ``(next t, finished)``."""
    x_axis = (rays[4, j] > 0, rays[4, j], rays[5, j])
    y_axis = (rays[6, j] > 0, rays[6, j], rays[7, j])
    return march_step(
        field, base[j], row_stride, width, height, rays[0, j], rays[1, j], rays[2, j],
        rays[3, j], x_axis, y_axis, t, t_max,
    )  # fmt: skip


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


# Two builds of each loop: threads pay off from a few thousand rays; below that the serial one
# avoids waking the thread pool (tens of microseconds, more than a one-world scan).
cast_parallel = njit(parallel=True, cache=True, nogil=True, boundscheck=False)(_cast)
cast_serial = njit(cache=True, nogil=True, boundscheck=False)(_cast)
contacts_parallel = njit(parallel=True, cache=True, nogil=True, boundscheck=False)(_contacts)
contacts_serial = njit(cache=True, nogil=True, boundscheck=False)(_contacts)


def _render(
    image, ranges, distance, nearest_beam, pixel, max_range, follower, target, pedestrians,
    follower_kernel, target_kernel, pedestrian_kernel, size, values,
):  # fmt: skip
    """Frames into ``image`` ``(B, P)``; ``follower`` ``(B, 2)``, ``target`` ``(B, 2)`` and
    ``pedestrians`` ``(B, M, 2)`` are (row, col) pixels; ``values`` the raster's (free, follower,
    target, pedestrian, obstacle)."""
    for b in prange(image.shape[0]):
        draw_pixels(
            image, b, ranges, distance, nearest_beam, pixel, max_range, values[0], values[4]
        )
        draw_stamps(
            image, b, follower, target, pedestrians, follower_kernel, target_kernel,
            pedestrian_kernel, size, values,
        )  # fmt: skip


render_parallel = njit(parallel=True, cache=True, nogil=True, boundscheck=False)(_render)
render_serial = njit(cache=True, nogil=True, boundscheck=False)(_render)


def _walk(
    position, velocity, goal, speed, radius, others, fields, bases, width, height, origin_x,
    origin_y, resolution, dt, substeps, p, scratch,
):  # fmt: skip
    for b in prange(position.shape[0]):
        walk_world(
            b, position, velocity, goal, speed, radius, others, fields, bases[b], width, height,
            origin_x, origin_y, resolution, dt, substeps, p, scratch,
        )  # fmt: skip


walk_parallel = njit(parallel=True, cache=True, nogil=True, boundscheck=False)(_walk)
walk_serial = njit(cache=True, nogil=True, boundscheck=False)(_walk)


def _gaps(robot, half_length, half_width, follower, centres, radii, out):
    for b in prange(robot.shape[0]):
        out[b, 0], out[b, 1] = pair_gaps(
            b, robot, half_length, half_width, follower, centres, radii
        )


gaps_parallel = njit(parallel=True, cache=True, nogil=True, boundscheck=False)(_gaps)
gaps_serial = njit(cache=True, nogil=True, boundscheck=False)(_gaps)


def _move(state, v, omega, constants, substeps, out):
    for b in prange(state.shape[0]):
        pair_step(b, state, v, omega, constants, substeps, out)


move_parallel = njit(parallel=True, cache=True, nogil=True, boundscheck=False)(_move)
move_serial = njit(cache=True, nogil=True, boundscheck=False)(_move)
