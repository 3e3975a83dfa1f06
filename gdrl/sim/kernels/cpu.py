"""The CPU kernels: numba ``njit``, cached on disk, a ``prange`` over chunks of rays or worlds.

The march runs a chunk's rays sweep by sweep, as the tensor reference does, and each sweep is
two loops: :func:`~gdrl.sim.kernels.rays.advance` and :func:`~gdrl.sim.kernels.rays.locate` of
every ray, which the vector unit runs (float32 and int32 lanes, eight rays an AVX2 instruction),
then the clearance of every ray's cell (a scalar loop of loads: LLVM emits no gathers for these
CPUs), into the arrays the next sweep reads. A ray marched alone waits on the chain of its own
iteration (about 75 cycles); the lanes and the independent loads overlap it
(``docs/performance.md``). A finished ray stays where it is, so sweeping it again changes
nothing; every ``COMPACT_EVERY`` sweeps the finished rays write their ranges out and the live
ones move up, so a sweep runs over the live rays only, contiguous. A chunk's state (512 rays,
ten rows of float32 and three of indices) stays in the first-level cache.
"""

from __future__ import annotations

import types

import numpy as np
from numba import njit, prange
from numba.extending import register_jitable

from gdrl.sim.kernels.bodies import body_contact
from gdrl.sim.kernels.crowd import pair_gaps, walk_world
from gdrl.sim.kernels.orca import orca_world
from gdrl.sim.kernels.pair import pair_step
from gdrl.sim.kernels.raster import draw_pixels, draw_stamps
from gdrl.sim.kernels.rays import advance, disc_hit, inverse, locate

CHUNK = 512  # rays a chunk
# sweeps between compactions (of 2 to 16 in benchmarks/march.py, 8 the fastest)
COMPACT_EVERY = 8
# a chunk's rows of float32 per ray: start x, y, direction x, y, inverse x, y; t; to the next x
# and y boundary; the clearance where the ray stands
SX, SY, DX, DY, IX, IY, T, TO_X, TO_Y, VALUE = range(10)


def _cast(
    field, bases, row_stride, width, height, starts, dx, dy, per_world, t_max, max_iterations,
    origins, resolution, centres, radii, max_range, ranges, converged, compact_every,
):  # fmt: skip
    n = dx.shape[0]
    for chunk in prange((n + CHUNK - 1) // CHUNK):
        lo, hi = chunk * CHUNK, min(chunk * CHUNK + CHUNK, n)
        _march(
            field, bases, row_stride, width, height, starts, dx, dy, per_world, t_max,
            max_iterations, lo, hi, compact_every, ranges, converged,
        )  # fmt: skip
        for ray in range(lo, hi):
            distance = ranges[ray] * resolution
            if centres.shape[1] > 0:
                world = ray // per_world
                hit = disc_hit(
                    origins[world, 0], origins[world, 1], dx[ray], dy[ray], centres, radii,
                    world, max_range,
                )  # fmt: skip
                distance = min(distance, hit)
            ranges[ray] = distance


@register_jitable
def _march(
    field, bases, row_stride, width, height, starts, dx, dy, per_world, t_max, max_iterations,
    lo, hi, compact_every, t_out, converged,
):  # fmt: skip
    """Rays ``lo`` to ``hi``, at most ``max_iterations`` steps each: their distances [cells],
    clamped to ``t_max``, into ``t_out``; whether they finished into ``converged``."""
    rays, base, ids = _lay_out(bases, starts, dx, dy, per_world, lo, hi)
    index = np.empty(hi - lo, dtype=np.int32)
    count, moves = hi - lo, 0
    _locate_all(rays, count, width, height, row_stride, index, False, t_max)
    _read(field, base, index, rays[VALUE], count)
    while True:
        count = _compact(rays, base, ids, count, t_max, t_out, converged)
        if count == 0 or moves == max_iterations:
            break
        sweeps = min(max(compact_every, 1), max_iterations - moves)
        for _ in range(sweeps):
            _locate_all(rays, count, width, height, row_stride, index, True, t_max)
            _read(field, base, index, rays[VALUE], count)
        moves += sweeps
    for j in range(count):  # the budget is spent: these rays report how far they got
        t_out[ids[j]] = min(rays[T, j], t_max)
        converged[ids[j]] = False


@register_jitable
def _lay_out(bases, starts, dx, dy, per_world, lo, hi):
    """The per-ray rows of rays ``lo`` to ``hi`` (``t`` = 0), their maps' base indices and their
    ray numbers. The world is counted along, not divided out (a 64-bit division is tens of
    cycles)."""
    m = hi - lo
    rays = np.empty((10, m), dtype=np.float32)
    base = np.empty(m, dtype=np.int64)
    ids = np.empty(m, dtype=np.int64)
    world, beam = lo // per_world, lo % per_world
    for j in range(m):
        rays[SX, j], rays[SY, j] = starts[world, 0], starts[world, 1]
        base[j], ids[j] = bases[world], lo + j
        beam += 1
        if beam == per_world:
            world, beam = world + 1, 0
    for j in range(m):
        rays[DX, j], rays[DY, j] = dx[lo + j], dy[lo + j]
        rays[IX, j], rays[IY, j] = inverse(dx[lo + j]), inverse(dy[lo + j])
        rays[T, j] = 0.0
    return rays, base, ids


@register_jitable
def _locate_all(rays, count, width, height, row_stride, index, step, t_max):
    """Every ray's cell ``index`` and distances to its cell's boundaries, after its step (if
    ``step``) from where it stood: one vector loop."""
    sx, sy, ddx, ddy, ix, iy = rays[SX], rays[SY], rays[DX], rays[DY], rays[IX], rays[IY]
    t, to_x, to_y, value = rays[T], rays[TO_X], rays[TO_Y], rays[VALUE]
    for j in range(count):
        tj = t[j]
        if step:
            tj, _ = advance(tj, value[j], to_x[j], to_y[j], t_max)
            t[j] = tj
        ox, oy = np.float32(ix[j] > 0), np.float32(iy[j] > 0)
        index[j], to_x[j], to_y[j] = locate(
            sx[j], sy[j], ddx[j], ddy[j], ox, ix[j], oy, iy[j], tj, width, height, row_stride
        )


@register_jitable
def _read(field, base, index, value, count):
    """The clearance of every ray's cell: a loop of independent loads."""
    for j in range(count):
        value[j] = field[base[j] + index[j]]


@register_jitable
def _compact(rays, base, ids, count, t_max, t_out, converged):
    """The finished rays' distances out; the live ones moved up in order. Returns how many live."""
    kept = 0
    for j in range(count):
        if rays[VALUE, j] < 0 or rays[T, j] >= t_max:
            t_out[ids[j]] = min(rays[T, j], t_max)
            converged[ids[j]] = True
            continue
        for row in range(10):
            rays[row, kept] = rays[row, j]
        base[kept], ids[kept] = base[j], ids[j]
        kept += 1
    return kept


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


def _builds(loop):
    """``(parallel, serial)`` builds of ``loop``: threads pay off from a few thousand rays; below
    that the serial one avoids waking the thread pool (tens of microseconds, more than a
    one-world scan). numba's disk cache names an entry by the function's module, qualified name
    and line, not by its flags, so two builds of one function would share one entry and the one
    saved first would serve both: the parallel build compiles a renamed copy."""
    twin = types.FunctionType(
        loop.__code__, loop.__globals__, f"{loop.__name__}_parallel", loop.__defaults__,
        loop.__closure__,
    )  # fmt: skip
    twin.__qualname__ = f"{loop.__qualname__}_parallel"
    flags = dict(cache=True, nogil=True, boundscheck=False)
    return njit(parallel=True, **flags)(twin), njit(**flags)(loop)


cast_parallel, cast_serial = _builds(_cast)
contacts_parallel, contacts_serial = _builds(_contacts)


def _render(
    image, ranges, distance, nearest_beam, pixel, max_range, follower, target, pedestrians,
    follower_kernel, target_kernel, pedestrian_kernel, size, values,
):  # fmt: skip
    """Frames into ``image`` ``(B, P)``; ``follower`` ``(B, 2)``, ``target`` ``(B, 2)`` and
    ``pedestrians`` ``(B, M, 2)`` are (row, col) pixels; ``values`` the raster's (free, follower,
    target, pedestrian, obstacle)."""
    for b in prange(image.shape[0]):
        seen = np.empty(distance.shape[0], dtype=np.float32)
        draw_pixels(
            image, b, ranges, distance, nearest_beam, pixel, max_range, values[0], values[4], seen
        )
        draw_stamps(
            image, b, follower, target, pedestrians, follower_kernel, target_kernel,
            pedestrian_kernel, size, values,
        )  # fmt: skip


render_parallel, render_serial = _builds(_render)


def _walk(
    position, velocity, goal, speed, radius, others, fields, bases, width, height, origin_x,
    origin_y, resolution, dt, substeps, p, scratch,
):  # fmt: skip
    for b in prange(position.shape[0]):
        walk_world(
            b, position, velocity, goal, speed, radius, others, fields, bases[b], width, height,
            origin_x, origin_y, resolution, dt, substeps, p, scratch,
        )  # fmt: skip


walk_parallel, walk_serial = _builds(_walk)


def _orca(
    position, velocity, goal, speed, radius, discs, bodies, geometry, fields, bases, width,
    height, origin, substeps, turns, p, lines, work,
):  # fmt: skip
    for b in prange(position.shape[0]):
        orca_world(
            b, position, velocity, goal, speed, radius, discs, bodies, geometry, fields, bases[b],
            width, height, origin, substeps, turns, p, lines[b], work[b],
        )  # fmt: skip


orca_parallel, orca_serial = _builds(_orca)


def _gaps(robot, half_length, half_width, follower, centres, radii, out):
    for b in prange(robot.shape[0]):
        out[b, 0], out[b, 1] = pair_gaps(
            b, robot, half_length, half_width, follower, centres, radii
        )


gaps_parallel, gaps_serial = _builds(_gaps)


def _move(state, v, omega, constants, substeps, out):
    for b in prange(state.shape[0]):
        pair_step(b, state, v, omega, constants, substeps, out)


move_parallel, move_serial = _builds(_move)
