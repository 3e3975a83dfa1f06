"""The social-force walk of :func:`gdrl.envs.crowd._integrate`, one world at a time.

Helbing and Molnár's model as :func:`gdrl.sim.crowd.social_forces` computes it, with the same
operations in float32: the desired force, the elliptic pairwise repulsion with its field-of-view
weight, the wall repulsion from the distance field, explicit Euler substeps, the speed cap, and
moves into an obstacle's clearance refused. All pedestrians of a world move from the same old
state (a synchronous update, as the tensor code). ``p`` holds the model's constants, in the
order of :func:`gdrl.sim.kernels.crowd_parameters`.
"""

from __future__ import annotations

import math

from numba import float32
from numba.extending import register_jitable

from gdrl.sim.kernels.rays import cell


@register_jitable
def lookup(field, base, width, height, x, y, origin_x, origin_y, resolution):
    """The flat index of the cell holding ``(x, y)``, or -1 off the map (as
    :meth:`gdrl.sim.grid.GridStack.flat_index`)."""
    col = cell((x - origin_x) / resolution, True, width)
    row = cell((y - origin_y) / resolution, True, height)
    if col < 0 or col >= width or row < 0 or row >= height:
        return -1
    return base + row * width + col


@register_jitable
def repulsion(ex, ey, rx, ry, vx, vy, p):
    """The force on a pedestrian with heading ``(ex, ey)`` from a source at offset ``(rx, ry)``
    (the pedestrian minus the source) moving at ``(vx, vy)``."""
    speed = math.sqrt(vx * vx + vy * vy)
    scale = p[2] * speed / max(speed, float32(1e-6))  # step_time |v| / |v|
    sx, sy = scale * vx, scale * vy
    qx, qy = rx - sx, ry - sy
    rn = math.sqrt(rx * rx + ry * ry)
    qn = math.sqrt(qx * qx + qy * qy)
    total = rn + qn
    b = float32(0.5) * math.sqrt(max(total * total - (sx * sx + sy * sy), float32(1e-12)))
    # one division per norm, not per component (the tensor code divides each)
    inverse_r = float32(1.0) / max(rn, float32(1e-6))
    inverse_q = float32(1.0) / max(qn, float32(1e-6))
    ux = rx * inverse_r + qx * inverse_q
    uy = ry * inverse_r + qy * inverse_q
    grad = total / (float32(4.0) * max(b, float32(1e-6)))
    magnitude = p[1] * float32(math.exp(-b * p[10]))  # V0 / sigma exp(-b / sigma)
    fx, fy = magnitude * (grad * ux), magnitude * (grad * uy)
    seen = ex * -fx + ey * -fy >= math.sqrt(fx * fx + fy * fy) * p[5]
    weight = float32(1.0) if seen else p[6]
    return weight * fx, weight * fy


@register_jitable
def accelerate(b, a, position, velocity, goal, speed, others, wall, p):
    """The acceleration of pedestrian ``a`` of world ``b``; ``wall`` = (distance to the wall
    minus its radius, clamped at 0, and the unit normal away from it)."""
    gx, gy = goal[b, a, 0] - position[b, a, 0], goal[b, a, 1] - position[b, a, 1]
    norm = max(float32(math.sqrt(gx * gx + gy * gy)), float32(1e-6))
    ex, ey = gx / norm, gy / norm
    ax = (speed[b, a] * ex - velocity[b, a, 0]) / p[0]
    ay = (speed[b, a] * ey - velocity[b, a, 1]) / p[0]
    for s in range(position.shape[1] + others.shape[1]):
        if s == a:
            continue
        if s < position.shape[1]:
            ox, oy = position[b, s, 0], position[b, s, 1]
            vx, vy = velocity[b, s, 0], velocity[b, s, 1]
        else:
            ox, oy = others[b, s - position.shape[1], 0], others[b, s - position.shape[1], 1]
            vx, vy = others[b, s - position.shape[1], 2], others[b, s - position.shape[1], 3]
        fx, fy = repulsion(ex, ey, position[b, a, 0] - ox, position[b, a, 1] - oy, vx, vy, p)
        ax, ay = ax + fx, ay + fy
    distance, nx, ny = wall
    push = p[7] / p[8] * float32(math.exp(-distance / p[8]))
    return ax + push * nx, ay + push * ny


@register_jitable
def walk_world(b, position, velocity, goal, speed, radius, others, distance, normal, clearance,
               base, width, height, origin_x, origin_y, resolution, dt, substeps, p, scratch):  # fmt: skip
    """``substeps`` Euler steps of world ``b``'s pedestrians, in place; ``scratch`` ``(B, N, 2)``
    holds the accelerations."""
    n = position.shape[1]
    h = float32(dt / substeps)
    accel = scratch[b]
    for _ in range(substeps):
        for a in range(n):
            x, y = position[b, a, 0], position[b, a, 1]
            i = lookup(distance, base, width, height, x, y, origin_x, origin_y, resolution)
            gap = max((distance[i] if i >= 0 else float32(0.0)) - radius[b, a], float32(0.0))
            nx = normal[i, 0] if i >= 0 else float32(0.0)
            ny = normal[i, 1] if i >= 0 else float32(0.0)
            accel[a, 0], accel[a, 1] = accelerate(
                b, a, position, velocity, goal, speed, others, (gap, nx, ny), p
            )
        for a in range(n):
            vx = velocity[b, a, 0] + h * accel[a, 0]
            vy = velocity[b, a, 1] + h * accel[a, 1]
            cap = p[9] * speed[b, a]
            scale = min(
                cap / max(float32(math.sqrt(vx * vx + vy * vy)), float32(1e-6)), float32(1.0)
            )
            vx, vy = vx * scale, vy * scale
            mx = position[b, a, 0] + h * vx
            my = position[b, a, 1] + h * vy
            i = lookup(clearance, base, width, height, mx, my, origin_x, origin_y, resolution)
            free = (clearance[i] if i >= 0 else float32(0.0)) >= radius[b, a]
            if free:
                position[b, a, 0], position[b, a, 1] = mx, my
                velocity[b, a, 0], velocity[b, a, 1] = vx, vy
            else:
                velocity[b, a, 0], velocity[b, a, 1] = float32(0.0), float32(0.0)


@register_jitable
def nearest_gap(points, b, centres, radii):
    """The smallest distance from world ``b``'s ``points`` ``(B, P, 2)`` to the rim of any of its
    discs (negative inside one, ``inf`` with none), as :func:`gdrl.sim.crowd.disc_clearance`."""
    best = float32(math.inf)
    for i in range(points.shape[1]):
        for n in range(centres.shape[1]):
            dx = points[b, i, 0] - centres[b, n, 0]
            dy = points[b, i, 1] - centres[b, n, 1]
            best = min(best, float32(math.sqrt(dx * dx + dy * dy)) - radii[b, n])
    return best
