"""The CUDA kernel: ``numba-cuda``, one thread per ray (a GPU hides each ray's latency with its
other warps), on torch's tensors without a copy (``__cuda_array_interface__``) and on torch's
current stream. Imported only where ``numba.cuda`` finds a GPU."""

from __future__ import annotations

import torch
from numba import cuda

from gdrl.sim.kernels.rays import disc_hit, march_ray

THREADS = 128


@cuda.jit
def _cast_kernel(
    field, bases, row_stride, width, height, starts, dx, dy, per_world, t_max, max_iterations,
    origins, resolution, centres, radii, max_range, ranges, converged,
):  # fmt: skip
    ray = cuda.grid(1)
    if ray >= dx.shape[0]:
        return
    world = ray // per_world
    t, finished = march_ray(
        field, bases[world], row_stride, width, height, starts[world, 0], starts[world, 1],
        dx[ray], dy[ray], t_max, max_iterations,
    )  # fmt: skip
    distance = t * resolution
    if centres.shape[1] > 0:
        hit = disc_hit(
            origins[world, 0], origins[world, 1], dx[ray], dy[ray], centres, radii, world,
            max_range,
        )  # fmt: skip
        distance = min(distance, hit)
    ranges[ray] = distance
    converged[ray] = finished


def cast(*args) -> None:
    """Launches the march; the tensors in ``args`` are passed as device arrays."""
    stream = cuda.external_stream(torch.cuda.current_stream().cuda_stream)
    arrays = [cuda.as_cuda_array(a) if isinstance(a, torch.Tensor) else a for a in args]
    n = args[6].shape[0]
    _cast_kernel[(n + THREADS - 1) // THREADS, THREADS, stream](*arrays)
