"""The egocentric raster of :class:`gdrl.sim.raster.EgocentricRaster`, one world at a time.

The per-pixel constants (distance to the centre, nearest beam) and the discs' pixel offsets are
the raster's own; the kernel draws what its ``render`` draws: free and unseen pixels, the follower and the
target, obstacles over them, pedestrians over everything (in one pass over the pixels, the
stamps then skipping the obstacles).
"""

from __future__ import annotations

from numba.extending import register_jitable


@register_jitable
def stamp(image, b, row, col, kernel, value, size, under):
    """Writes ``value`` on the pixels of ``kernel`` ``(K, 2)`` around ``(row, col)``, clipped to
    the image, but not over pixels of value ``under``."""
    for k in range(kernel.shape[0]):
        r = row + kernel[k, 0]
        c = col + kernel[k, 1]
        if 0 <= r < size and 0 <= c < size and image[b, r * size + c] != under:
            image[b, r * size + c] = value


@register_jitable
def draw_pixels(image, b, ranges, distance, nearest_beam, pixel, max_range, free, obstacle, seen):
    """Every pixel of world ``b`` free, unseen (0) or an obstacle, before :func:`draw_stamps`;
    ``seen`` ``(P,)`` float32 scratch.

    Two loops: the range each pixel's beam saw (loads, which LLVM does not gather on these
    CPUs), then the pixels' values with no branch, a loop the vector unit runs. The kernel's loop
    over worlds calls this and the stamps itself, with the values as scalars: numba builds the
    pixel loop several times slower where it shares a function with the stamps and the tuple of
    values (``docs/performance.md``).
    """
    for p in range(distance.shape[0]):
        seen[p] = ranges[b, nearest_beam[p]]
    for p in range(distance.shape[0]):
        hit = (abs(seen[p] - distance[p]) <= pixel) & (seen[p] < max_range)
        lit = free if distance[p] < seen[p] else 0
        image[b, p] = obstacle if hit else lit


@register_jitable
def draw_stamps(
    image, b, follower, target, pedestrians, follower_kernel, target_kernel, pedestrian_kernel,
    size, values,
):  # fmt: skip
    """The follower, the target and the pedestrians of world ``b`` over its pixels."""
    _, follower_value, target_value, pedestrian_value, obstacle = values
    # obstacles are drawn over the follower and the target: these skip the obstacle pixels
    stamp(image, b, follower[b, 0], follower[b, 1], follower_kernel, follower_value, size, obstacle)
    stamp(image, b, target[b, 0], target[b, 1], target_kernel, target_value, size, obstacle)
    for m in range(pedestrians.shape[1]):
        stamp(
            image, b, pedestrians[b, m, 0], pedestrians[b, m, 1], pedestrian_kernel,
            pedestrian_value, size, -1,
        )  # fmt: skip
