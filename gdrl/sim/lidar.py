"""A 2D LiDAR: ray casting on occupancy grids, batched over worlds and beams.

Beams are evenly spaced over 360 degrees, beam 0 straight ahead, counter-clockwise.

The caster walks every ray through the grid cells it crosses (exact, like Amanatides-Woo DDA),
but skips through open space by the cell's clearance, a lower bound on the distance to the nearest
obstacle (see :mod:`gdrl.sim.grid`): a step is the larger of "to the next cell boundary" and "the
clearance", so no obstacle cell can be jumped over and the hit is exact (to ``1e-4`` of a cell).
All rays advance together for a fixed number of iterations, so there is no host sync; a ray that
has not finished after ``max_iterations`` reports the distance it has proved free (a lower bound,
see ``return_converged``). On the default maps 40 iterations finish every ray (tests, benchmark).

The x and y parts of every ray are stacked in one ``(2, N)`` tensor so an iteration is about a
dozen tensor ops. On the CPU, finished rays are dropped every 8 iterations (most rays finish in a
few; reading how many are left is free there, where on an accelerator it would be a host sync, so
accelerators march every ray the full count). ``compile=True`` fuses an iteration into one kernel
with ``torch.compile`` (a few seconds of compilation once per process; the speed-up is measured in
``docs/performance.md``).

This tensor code is the reference. Where numba's kernels are available (:mod:`gdrl.sim.kernels`,
``backend="auto"``, the default), the march runs there instead, with the same steps in float32
(ranges within ``1e-5`` m of the reference's, checked by the tests) and without the tensor ops'
memory traffic. Pedestrians and other discs in the way (``discs``) are cut in by
:func:`gdrl.sim.crowd.ray_disc_ranges` here, and inside the kernel there.
"""

from __future__ import annotations

import math
from functools import cache

import torch
from torch import Tensor

from gdrl.compiling import compile_or_eager
from gdrl.sim import kernels
from gdrl.sim.crowd import ray_disc_ranges
from gdrl.sim.grid import GridStack

__all__ = ["beam_angles", "cast_rays", "lidar_scan"]

_EPS_CELLS = 1e-4  # nudge past a cell boundary so the floor lands in the next cell


def beam_angles(num_beams: int, *, device=None, dtype=torch.float32) -> Tensor:
    """Beam angles in the sensor frame, ``(num_beams,)`` [rad]: 0 ahead, counter-clockwise."""
    if num_beams < 1:
        raise ValueError(f"num_beams must be >= 1, got {num_beams}")
    return torch.arange(num_beams, device=device, dtype=dtype) * (2 * math.pi / num_beams)


def _cell(position, positive, low, high):
    """The cell a ray is in; on a boundary, the cell it is entering (the DDA convention)."""
    return torch.where(positive, torch.floor(position), torch.ceil(position) - 1).clamp_(low, high)


def _march(t, start, direction, positive, offset, inverse, base, low, high, field, row_stride: int):
    """One iteration for all rays: ``t`` ``(N,)`` in cells; per-ray inputs ``(2, N)`` or ``(N,)``."""
    position = torch.addcmul(start, direction, t)
    cell = _cell(position, positive, low, high)
    value = field[(cell[1] * row_stride + cell[0] + base).long()]
    to_boundary = ((cell + offset - position) * inverse).amin(0)
    step = torch.maximum(to_boundary + _EPS_CELLS, value)
    return t + step.masked_fill_(value < 0, 0.0)  # inside an obstacle (or off the map): stay


_CHUNK = 8  # iterations between compactions


def _march_chunk(t, *args):
    for _ in range(_CHUNK):
        t = _march(t, *args)
    return t


@cache
def _compiled_chunk():
    # One graph per chunk keeps dynamo's per-call overhead (~0.1 ms) off every iteration; dynamic
    # shapes: the compacted march runs on fewer rays every chunk and one graph serves all sizes.
    # A failed compilation warns once and marches eagerly (the same ranges).
    return compile_or_eager(_march_chunk, what="lidar.compile", dynamic=True)


def cast_rays(
    grids: GridStack,
    map_index: Tensor,
    origins: Tensor,
    angles: Tensor,
    max_range: float,
    *,
    max_iterations: int = 40,
    compile: bool = False,
    compact: bool | None = None,
    return_converged: bool = False,
    backend: str = "auto",
    discs: tuple[Tensor, Tensor] | None = None,
):
    """Distance [m] from ``origins`` along world ``angles`` to the first occupied cell.

    Args:
        grids: the maps.
        map_index: ``(B,)`` which map each world uses.
        origins: ``(B, 2)`` ray origins [m].
        angles: ``(B, R)`` ray directions in the world frame [rad].
        max_range: rays that hit nothing within it return ``max_range`` [m].
        max_iterations: the march's iteration budget per ray.
        compile: fuse an iteration into one kernel with ``torch.compile``.
        compact: drop finished rays every 8 iterations. It needs the count of unfinished rays on
            the host, which is free on the CPU and a sync elsewhere, so ``None`` means "on the CPU
            only". Results are identical either way.
        backend: ``"auto"`` (the fused kernel where available, else this tensor code),
            ``"kernel"`` or ``"torch"``; ``compile`` and ``compact`` apply to ``"torch"``.
        discs: ``(centres (B, N, 2), radii (B, N))`` [m], e.g. pedestrians: a ray stops at the
            first disc in front of the walls.

    Returns:
        ``(B, R)`` ranges [m]; with ``return_converged``, also a ``(B, R)`` bool of the rays that
        finished (hit, or passed ``max_range``) within ``max_iterations``.
    """
    if max_range <= 0:
        raise ValueError(f"max_range must be > 0 [m], got {max_range}")
    if max_iterations < 1:
        raise ValueError(f"max_iterations must be >= 1, got {max_iterations}")
    if kernels.uses_kernel(backend, angles.device):
        ranges, converged = kernels.cast_rays(
            grids, map_index, origins, angles, max_range, max_iterations=max_iterations,
            discs=discs,
        )  # fmt: skip
        return (ranges, converged) if return_converged else ranges
    if compact is None:
        compact = angles.device.type == "cpu"
    shape = angles.shape
    angles = angles.reshape(-1)
    rays, shared = _rays(grids, map_index, origins, angles, per_world=shape[-1])
    t_max = max_range / grids.resolution
    low, high, flat, row_stride = shared

    def finished(t, start, direction, positive, offset, inverse, base):
        cell = _cell(torch.addcmul(start, direction, t), positive, low, high)
        return (flat[(cell[1] * row_stride + cell[0] + base).long()] < 0) | (t >= t_max)

    chunk = _compiled_chunk() if compile else _march_chunk
    t = torch.zeros_like(angles)
    if compact:
        t = _march_compacted(t, rays, shared, chunk, max_iterations, finished)
    else:
        full, rest = divmod(max_iterations, _CHUNK)
        for _ in range(full):  # all rays of all worlds advance together
            t = chunk(t, *rays, *shared)
        for _ in range(rest):
            t = _march(t, *rays, *shared)
    ranges = (t.clamp(max=t_max) * grids.resolution).reshape(shape)
    if discs is not None:
        ranges = torch.minimum(
            ranges, ray_disc_ranges(origins, angles.view(shape), *discs, max_range)
        )
    if return_converged:
        return ranges, finished(t, *rays).reshape(shape)
    return ranges


def _rays(grids: GridStack, map_index: Tensor, origins: Tensor, angles: Tensor, per_world: int):
    """The march's per-ray inputs ``(start, direction, positive, offset, inverse, base)``, last dim
    ``N`` (flat ``angles``), and the shared ones ``(low, high, field, row_stride)``."""
    h, w = grids.shape
    field = grids.march_field
    row_stride = w + 2
    start = grids.cell_coordinates(origins).T.repeat_interleave(per_world, dim=1)  # (2, N)
    direction = torch.stack((torch.cos(angles), torch.sin(angles)))
    # A point on a cell boundary belongs to the cell the ray enters, and a zero component counts
    # as positive: the distance to the boundary the ray runs along (or nearly along) is then
    # +huge, never 0. Otherwise such a ray crawled by _EPS_CELLS per iteration (a pinned bug).
    positive = direction >= 0
    offset = positive.to(direction.dtype)
    inverse = torch.where(
        positive, direction.clamp_min(1e-12), direction.clamp_max(-1e-12)
    ).reciprocal_()
    low = torch.tensor(-1.0, device=angles.device)
    high = torch.tensor([float(w), float(h)], device=angles.device).view(2, 1)
    # Flat index of cell (0, 0) of each ray's map in the padded field.
    base = (map_index * field[0].numel() + row_stride + 1).to(angles.dtype)
    base = base.repeat_interleave(per_world)
    rays = (start, direction, positive, offset, inverse, base)
    return rays, (low, high, field.reshape(-1), row_stride)


def _march_compacted(t, rays, shared, chunk, max_iterations: int, finished):
    """The march with finished rays dropped after every chunk of iterations (CPU)."""
    full, rest = divmod(max_iterations, _CHUNK)
    active = torch.arange(t.numel(), device=t.device)
    sub, sub_t = rays, t
    for i in range(full + (rest > 0)):
        if i < full:
            sub_t = chunk(sub_t, *sub, *shared)
        else:
            for _ in range(rest):
                sub_t = _march(sub_t, *sub, *shared)
        t[active] = sub_t
        keep = ~finished(sub_t, *sub)
        if not keep.any():  # a host read: free on the CPU, where this path runs by default
            break
        active, sub_t = active[keep], sub_t[keep]
        sub = tuple(r[..., keep] for r in sub)
    return t


def lidar_scan(
    grids: GridStack,
    map_index: Tensor,
    poses: Tensor,
    beams: Tensor,
    max_range: float,
    *,
    noise_std: float = 0.0,
    generator: torch.Generator | None = None,
    max_iterations: int = 40,
    compile: bool = False,
    backend: str = "auto",
    discs: tuple[Tensor, Tensor] | None = None,
) -> Tensor:
    """A scan from sensors at ``poses`` ``(B, 3)`` = ``(x, y, yaw)``, beams ``(R,)`` in the sensor frame.

    ``backend`` and ``discs`` are those of :func:`cast_rays`. Gaussian range noise of
    ``noise_std`` [m] is added, then ranges are clipped to ``[0, max_range]``.
    Returns ``(B, R)`` [m].
    """
    angles = poses[:, 2:3] + beams
    ranges = cast_rays(
        grids,
        map_index,
        poses[:, :2],
        angles,
        max_range,
        max_iterations=max_iterations,
        compile=compile,
        backend=backend,
        discs=discs,
    )
    if noise_std > 0:
        noise = torch.randn(ranges.shape, generator=generator, device=ranges.device)
        ranges = (ranges + noise_std * noise).clamp(0.0, max_range)
    return ranges
