"""Fused kernels for the simulator's hot loops, compiled with numba for the CPU and CUDA.

The kernels are the default path wherever they are available (``backend="auto"`` in
:func:`gdrl.sim.lidar.cast_rays`); the tensor code they replace stays the reference and the
fallback. They are written once, in :mod:`gdrl.sim.kernels.rays`, and compiled for each target:

* the CPU with numba, a core dependency: ``njit``, a ``prange`` over rays, cached on disk;
* CUDA with ``numba-cuda`` (the ``gpu`` extra): one thread per ray.

Why numba and not NVIDIA Warp, Triton or a C++ extension is in ``docs/design.md``.
"""

from __future__ import annotations

import functools

import numpy as np
import torch
from torch import Tensor

__all__ = ["BACKENDS", "available", "cast_rays", "uses_kernel"]

BACKENDS = ("auto", "kernel", "torch")

PARALLEL_RAYS = 4096  # from this many rays on, the CPU kernel runs on torch's threads


def _drop_stale_cache() -> None:
    """numba keys a cached kernel by the time stamp of its own file, not of the functions it
    calls from other files (:mod:`~gdrl.sim.kernels.rays` and the rest): an edit there would
    run the old machine code. So the cache is dropped whenever any kernel source changed."""
    import hashlib
    from pathlib import Path

    here = Path(__file__).resolve().parent
    digest = hashlib.sha1(b"".join(f.read_bytes() for f in sorted(here.glob("*.py")))).hexdigest()
    cache = here / "__pycache__"
    stamp = cache / "kernels.sha1"
    try:
        if stamp.exists() and stamp.read_text() == digest:
            return
        for stale in [*cache.glob("cpu.*.nbi"), *cache.glob("cpu.*.nbc")]:
            stale.unlink(missing_ok=True)
        cache.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:  # a read-only install: numba caches elsewhere, keyed by the installed files
        pass


@functools.cache
def _cpu():
    try:
        _drop_stale_cache()
        from gdrl.sim.kernels import cpu
    except ImportError:  # numba missing or broken: the tensor reference serves
        return None
    return cpu


@functools.cache
def _cuda():
    try:
        from numba import cuda as numba_cuda

        if not numba_cuda.is_available():
            return None
        from gdrl.sim.kernels import cuda
    except Exception:  # no numba-cuda, no driver: the tensor reference serves
        return None
    return cuda


def available(device: torch.device | str) -> bool:
    """Whether the fused kernels can run on ``device`` here."""
    kind = torch.device(device).type
    if kind == "cpu":
        return _cpu() is not None
    if kind == "cuda":
        return _cuda() is not None
    return False


def uses_kernel(backend: str, device) -> bool:
    """Whether ``backend`` (one of :data:`BACKENDS`) runs the fused kernel on ``device``:
    ``"kernel"`` insists (an error where there is none), ``"auto"`` takes it where there is one."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if backend == "torch":
        return False
    if available(device):
        return True
    if backend == "kernel":
        raise ValueError(
            f"backend='kernel': no fused kernel for {torch.device(device)} here "
            "(the CPU needs numba, CUDA needs numba-cuda: pip install 'gdrl[gpu]')"
        )
    return False


def cast_rays(
    grids, map_index: Tensor, origins: Tensor, angles: Tensor, max_range: float, *,
    max_iterations: int, discs: tuple[Tensor, Tensor] | None = None,
    compact_every: int | None = None,
) -> tuple[Tensor, Tensor]:  # fmt: skip
    """The kernel twin of :func:`gdrl.sim.lidar.cast_rays` (``angles`` ``(B, R)``), with the
    ray-disc hits of ``discs`` = ``(centres (B, N, 2), radii (B, N))`` [m] folded in. Returns
    ``(ranges [m], converged)``, ``(B, R)`` each. ``compact_every``: the CPU kernel's sweeps
    between compactions of a chunk's live rays (default ``cpu.COMPACT_EVERY``; the ranges are
    the same for any)."""
    device = angles.device
    batch, per_world = angles.shape
    field = grids.march_field
    h, w = grids.shape
    if (h + 2) * (w + 2) >= 2**31:  # the kernels index a map in int32, its cells in float32
        raise ValueError(f"a map of {h} x {w} cells is too large for the ray kernels")
    bases = map_index.to(torch.int64) * field[0].numel() + (w + 2) + 1
    if discs is None:
        centres, radii = origins.new_zeros(batch, 0, 2), origins.new_zeros(batch, 0)
    else:
        centres, radii = (d.to(torch.float32).contiguous() for d in discs)
    flat = angles.reshape(-1).to(torch.float32)
    origins = origins.to(torch.float32).contiguous()
    starts = grids.cell_coordinates(origins).contiguous()
    ranges = torch.empty(flat.shape, device=device)
    converged = torch.empty(flat.shape, dtype=torch.bool, device=device)
    # the directions as the reference computes them, so both march the same rays
    args = (
        field.reshape(-1), bases, np.int32(w + 2), np.float32(w), np.float32(h), starts,
        torch.cos(flat), torch.sin(flat), per_world, np.float32(max_range / grids.resolution),
        int(max_iterations), origins, np.float32(grids.resolution), centres, radii,
        np.float32(max_range), ranges, converged,
    )  # fmt: skip
    if device.type == "cuda":
        _cuda().cast(*args)
    else:
        _cast_cpu(flat.numel(), args, compact_every)
    return ranges.view(batch, per_world), converged.view(batch, per_world)


def _cast_cpu(n: int, args, compact_every: int | None = None) -> None:
    arrays = [a.numpy() if isinstance(a, Tensor) else a for a in args]  # views, no copies
    every = _cpu().COMPACT_EVERY if compact_every is None else int(compact_every)
    if every < 1:
        raise ValueError(f"compact_every must be >= 1, got {every}")
    _launch("cast", n, [*arrays, every])


def _launch(kernel: str, work: int, args, threshold: int = PARALLEL_RAYS) -> None:
    """Runs ``kernel``'s parallel build on torch's threads when ``work`` (rays, points or
    pixels) reaches ``threshold``, its serial build below (no thread pool to wake)."""
    import numba

    cpu = _cpu()
    if work >= threshold:
        numba.set_num_threads(min(torch.get_num_threads(), numba.config.NUMBA_NUM_THREADS))
        getattr(cpu, f"{kernel}_parallel")(*args)
    else:
        getattr(cpu, f"{kernel}_serial")(*args)


def on_cpu(backend: str, device) -> bool:
    """Whether a CPU-only kernel (the raster, the body contacts) runs for ``backend`` on
    ``device``; on CUDA those stay tensor code, which a GPU runs well."""
    return torch.device(device).type == "cpu" and uses_kernel(backend, device)


def body_contacts(grids, map_index: Tensor, bodies) -> dict[str, Tensor]:
    """The kernel twin of :meth:`gdrl.sim.robot.GuidePair.contacts`: ``bodies`` is
    ``((robot_points, robot_pose), (follower_points, follower_pose), (cane_points, cane_pose))``,
    points ``(N, 2)`` in the body frame (the cane's may be empty) and poses ``(B, 3)``. Returns
    ``robot``, ``follower``, ``robot_in_margin``, ``follower_in_margin``, ``(B,)`` bool each."""
    h, w = grids.shape
    batch = map_index.shape[0]
    points, poses = [], []
    for body_points, pose in bodies:
        points.append(body_points.to(torch.float32).contiguous().numpy())
        placed = torch.stack(
            (pose[:, 0], pose[:, 1], torch.cos(pose[:, 2]), torch.sin(pose[:, 2])), 1
        )
        poses.append(placed.to(torch.float32).contiguous().numpy())
    bases = (map_index.to(torch.int64) * (h * w)).numpy()
    out = torch.empty(batch, 4, dtype=torch.bool)
    args = (
        *points, *poses, grids.occupied.reshape(-1).numpy(), grids.inflated.reshape(-1).numpy(),
        bases, w, h, np.float32(grids.origin[0]), np.float32(grids.origin[1]),
        np.float32(grids.resolution), out.numpy(),
    )  # fmt: skip
    _launch("contacts", batch * points[0].shape[0], args)
    names = ("robot", "follower", "robot_in_margin", "follower_in_margin")
    return {name: out[:, i] for i, name in enumerate(names)}


def render(raster, lidar_ranges: Tensor, follower: Tensor, target: Tensor, pedestrians) -> Tensor:
    """The kernel twin of :meth:`gdrl.sim.raster.EgocentricRaster.render`, from the pixels
    ``(B, 2)`` (``(B, M, 2)`` for ``pedestrians``, or None) the raster placed; ``(B, P)`` uint8."""
    from gdrl.sim import raster as r

    batch = lidar_ranges.shape[0]
    if pedestrians is None:
        pedestrians = follower.new_zeros(batch, 0, 2)
    image = torch.empty(batch, raster.size * raster.size, dtype=torch.uint8)
    arrays = [
        t.contiguous().numpy()
        for t in (image, lidar_ranges.to(torch.float32), raster.distance, raster.nearest_beam,
                  follower, target, pedestrians, raster.follower_kernel, raster.target_kernel,
                  raster.pedestrian_kernel)
    ]  # fmt: skip
    image_np, ranges, distance, beam, follower, target, peds, fk, tk, pk = arrays
    values = (np.uint8(r.FREE), np.uint8(r.FOLLOWER), np.uint8(r.TARGET), np.uint8(r.PEDESTRIAN),
              np.uint8(r.OBSTACLE))  # fmt: skip
    args = (
        image_np, ranges, distance, beam, np.float32(raster.pixel), np.float32(raster.max_range),
        follower, target, peds, fk, tk, pk, raster.size, values,
    )  # fmt: skip
    _launch("render", batch * distance.shape[0], args, threshold=PARALLEL_RAYS * 16)
    return image


def crowd_parameters(cfg) -> np.ndarray:
    """The social-force constants of a :class:`~gdrl.sim.crowd.PedestrianConfig`, in the order
    :mod:`gdrl.sim.kernels.crowd` reads them."""
    import math

    from gdrl.sim.crowd import DECAY_FLOOR

    return np.array(
        [
            cfg.relaxation_time, cfg.repulsion / cfg.repulsion_range, cfg.step_time,
            cfg.repulsion, cfg.repulsion_range, math.cos(math.radians(cfg.field_of_view / 2)),
            cfg.behind_weight, cfg.wall_repulsion, cfg.wall_range, cfg.max_speed_factor,
            1.0 / cfg.repulsion_range, DECAY_FLOOR, cfg.repulsion_cutoff,
            cfg.repulsion_cutoff * cfg.repulsion_range,
        ],
        dtype=np.float32,
    )  # fmt: skip


def orca_parameters(cfg, step: float) -> np.ndarray:
    """ORCA's constants of a :class:`~gdrl.sim.crowd.PedestrianConfig` for a substep of ``step``
    seconds, in the order :mod:`gdrl.sim.kernels.orca` reads them."""
    o = cfg.orca
    return np.array(
        [
            o.time_horizon, o.obstacle_horizon, o.wall_horizon, o.neighbour_distance,
            o.body_margin, o.horizon_distance, o.reaction_time, cfg.max_speed_factor, step,
        ],
        dtype=np.float32,
    )  # fmt: skip


def orca_walk(
    position, velocity, goal, speed, radius, map_index, bodies, dt, *, cfg, grids, normal,
    fields=None,
):  # fmt: skip
    """The kernel twin of :func:`gdrl.sim.people.orca.orca_integrate` (same arguments; ``bodies``
    a :class:`~gdrl.sim.people.PairBodies` or None): the new ``(position, velocity)``."""
    from gdrl.sim.people.heading import turns
    from gdrl.sim.people.powerlaw import pair_discs

    batch, n = speed.shape
    h, w = grids.shape
    f32 = torch.float32
    position = position.to(f32).contiguous().clone()
    velocity = velocity.to(f32).contiguous().clone()
    if bodies is None:
        discs, placed = position.new_zeros(batch, 0, 5), position.new_zeros(batch, 0)
        geometry = np.zeros(3, dtype=np.float32)
    else:
        centres, radii, moving, _ = pair_discs(bodies)
        discs = torch.cat((centres, radii.expand(batch, -1).unsqueeze(-1), moving), dim=-1)
        pose = bodies.pose
        placed = torch.cat((pose[:, :2], torch.cos(pose[:, 2:3]), torch.sin(pose[:, 2:3]),
                            bodies.hitch, bodies.follower), dim=-1)  # fmt: skip
        geometry = np.array([*bodies.half, bodies.follower_radius], dtype=np.float32)
    fields = walk_fields(grids, normal) if fields is None else fields
    tensors = (position, velocity, goal, speed, radius, discs, placed, fields, turns(cfg.orca))
    arrays = [t.to(f32).contiguous().numpy() for t in tensors]
    lines = np.empty((batch, 1 + discs.shape[1] + n, 4), dtype=np.float32)
    args = (
        *arrays[:7], geometry, arrays[7], (map_index.to(torch.int64) * (h * w)).numpy(), w, h,
        np.array([grids.origin[0], grids.origin[1], grids.resolution], dtype=np.float32),
        int(cfg.substeps), arrays[8], orca_parameters(cfg, dt / cfg.substeps),
        lines, np.empty((batch, n, 12), dtype=np.float32),
    )  # fmt: skip
    _launch("orca", batch * n, args, threshold=64)
    return position, velocity


def walk_fields(grids, normal: Tensor) -> Tensor:
    """``(K H W, 4)`` float32: each cell's distance to the walls, wall normal ``(K, H, W, 2)``
    and clearance side by side, as :func:`walk` reads them."""
    parts = (grids.distance.unsqueeze(-1), normal, grids.clearance.unsqueeze(-1))
    return torch.cat(parts, dim=-1).reshape(-1, 4).to(torch.float32).contiguous()


def walk(
    position, velocity, goal, speed, radius, map_index, others, dt, *, cfg, grids, normal,
    fields=None,
):  # fmt: skip
    """The kernel twin of :func:`gdrl.envs.crowd._integrate` (same arguments): the new
    ``(position, velocity)`` ``(B, N, 2)`` after ``cfg.substeps`` social-force steps.
    ``fields``: :func:`walk_fields` of ``grids`` and ``normal``, when the caller keeps them."""
    batch, n = speed.shape
    h, w = grids.shape
    position = position.to(torch.float32).contiguous().clone()
    velocity = velocity.to(torch.float32).contiguous().clone()
    if others is None:
        packed = position.new_zeros(batch, 0, 4)
    else:
        packed = torch.cat(others, dim=-1).to(torch.float32).contiguous()
    fields = walk_fields(grids, normal) if fields is None else fields
    tensors = (position, velocity, goal, speed, radius, packed, fields)
    arrays = [t.to(torch.float32).contiguous().numpy() for t in tensors]
    args = (
        *arrays, (map_index.to(torch.int64) * (h * w)).numpy(), w, h,
        np.float32(grids.origin[0]), np.float32(grids.origin[1]), np.float32(grids.resolution),
        np.float32(dt), int(cfg.substeps), crowd_parameters(cfg),
        np.empty((batch, n + packed.shape[1], 8), dtype=np.float32),
    )  # fmt: skip
    _launch("walk", batch * n, args, threshold=256)
    return position, velocity


def pair_clearance(pose: Tensor, half_size, follower: Tensor, centres: Tensor, radii: Tensor):
    """The kernel twin of :func:`gdrl.sim.crowd.box_clearance` for the robot at ``pose``
    ``(B, 3)`` (half its length and width ``half_size``) and of
    :func:`gdrl.sim.crowd.disc_clearance` for the follower's centre ``(B, 2)``: both ``(B,)``."""
    placed = torch.stack((pose[:, 0], pose[:, 1], torch.cos(pose[:, 2]), torch.sin(pose[:, 2])), 1)
    out = torch.empty(pose.shape[0], 2)
    tensors = (placed, follower, centres, radii)
    robot, follower, centres, radii = (t.to(torch.float32).contiguous().numpy() for t in tensors)
    half_length, half_width = (np.float32(h) for h in half_size)
    args = (robot, half_length, half_width, follower, centres, radii, out.numpy())
    _launch("gaps", pose.shape[0] * centres.shape[1], args)
    return out[:, 0], out[:, 1]


def pair_step(state: Tensor, v, omega, dt: float, *, cane_length: float, hitch_offset: float,
              substeps: int = 4) -> Tensor:  # fmt: skip
    """The kernel twin of :func:`gdrl.sim.kinematics.step` for float32 states ``(B, 4)`` and
    speeds and turn rates ``(B,)`` (or scalars): the new state."""
    if cane_length <= 0:
        raise ValueError(f"cane_length must be > 0, got {cane_length}")
    if substeps < 1 or int(substeps) != substeps:
        raise ValueError(f"substeps must be an integer >= 1, got {substeps}")
    batch = state.shape[0]

    def per_world(value) -> np.ndarray:
        value = torch.as_tensor(value, dtype=torch.float32, device="cpu").expand(batch)
        return value.contiguous().numpy()

    h = dt / substeps
    scalars = (dt, cane_length, hitch_offset, 0.5 * dt, 0.5 * h, h, h / 6.0)
    constants = tuple(np.float32(c) for c in scalars)
    out = torch.empty(batch, 4, dtype=torch.float32)
    args = (state.to(torch.float32).contiguous().numpy(), per_world(v), per_world(omega),
            constants, int(substeps), out.numpy())  # fmt: skip
    _launch("move", batch, args)
    return out
