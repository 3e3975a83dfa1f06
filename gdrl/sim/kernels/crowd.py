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
def lookup(base, width, height, x, y, origin_x, origin_y, resolution):
    """The flat index of the cell holding ``(x, y)``, or -1 off the map (as
    :meth:`gdrl.sim.grid.GridStack.flat_index`)."""
    col = cell((x - origin_x) / resolution, True, width)
    row = cell((y - origin_y) / resolution, True, height)
    if col < 0 or col >= width or row < 0 or row >= height:
        return -1
    return base + row * width + col


@register_jitable
def load_sources(b, position, velocity, others, p, sources):
    """World ``b``'s repulsion sources into ``sources`` ``(S, 6)``: its pedestrians, then the
    ``others`` (the robot and follower), each as its position, its look-ahead step
    ``step_time * v`` (the ellipse's axis), that step's squared length, and the squared distance
    beyond which the source's ``b`` passes the cutoff (``(|s| + cutoff sigma)^2``: ``|r|`` past
    ``|s| + c`` gives ``b >= sqrt(|r| (|r| - |s|)) > c``). Computed once per substep and source,
    not once per pair."""
    n = position.shape[1]
    for s in range(n + others.shape[1]):
        if s < n:
            ox, oy = position[b, s, 0], position[b, s, 1]
            vx, vy = velocity[b, s, 0], velocity[b, s, 1]
        else:
            ox, oy = others[b, s - n, 0], others[b, s - n, 1]
            vx, vy = others[b, s - n, 2], others[b, s - n, 3]
        speed = math.sqrt(vx * vx + vy * vy)
        scale = p[2] * speed / max(speed, float32(1e-6))  # step_time |v| / |v|
        sx, sy = scale * vx, scale * vy
        sources[s, 0], sources[s, 1] = ox, oy
        s2 = sx * sx + sy * sy
        sources[s, 2], sources[s, 3], sources[s, 4] = sx, sy, s2
        sources[s, 5] = (float32(math.sqrt(s2)) + p[13]) ** 2


@register_jitable
def repulsion(ex, ey, rx, ry, sx, sy, s2, p):
    """The force on a pedestrian with heading ``(ex, ey)`` from a source at offset ``(rx, ry)``
    (the pedestrian minus the source) whose look-ahead step is ``(sx, sy)``, ``s2`` its square."""
    qx, qy = rx - sx, ry - sy
    rn = math.sqrt(rx * rx + ry * ry)
    qn = math.sqrt(qx * qx + qy * qy)
    total = rn + qn
    b = float32(0.5) * math.sqrt(max(total * total - s2, float32(1e-12)))
    # one division per norm, not per component (the tensor code divides each)
    inverse_r = float32(1.0) / max(rn, float32(1e-6))
    inverse_q = float32(1.0) / max(qn, float32(1e-6))
    ux = rx * inverse_r + qx * inverse_q
    uy = ry * inverse_r + qy * inverse_q
    decay = b * p[10]
    if decay >= p[12]:  # past the cutoff
        return float32(0.0), float32(0.0)
    grad = total / (float32(4.0) * max(b, float32(1e-6)))
    magnitude = p[1] * float32(math.exp(-decay))  # V0 / sigma exp(-b / sigma)
    fx, fy = magnitude * (grad * ux), magnitude * (grad * uy)
    seen = ex * -fx + ey * -fy >= math.sqrt(fx * fx + fy * fy) * p[5]
    weight = float32(1.0) if seen else p[6]
    return weight * fx, weight * fy


@register_jitable
def accelerate(b, a, position, velocity, goal, speed, sources, wall, p):
    """The acceleration of pedestrian ``a`` of world ``b`` from the ``sources`` of
    :func:`load_sources`; ``wall`` = (distance to the wall minus its radius, clamped at 0, and
    the unit normal away from it)."""
    x, y = position[b, a, 0], position[b, a, 1]
    gx, gy = goal[b, a, 0] - x, goal[b, a, 1] - y
    norm = max(float32(math.sqrt(gx * gx + gy * gy)), float32(1e-6))
    ex, ey = gx / norm, gy / norm
    ax = (speed[b, a] * ex - velocity[b, a, 0]) / p[0]
    ay = (speed[b, a] * ey - velocity[b, a, 1]) / p[0]
    for s in range(sources.shape[0]):
        rx, ry = x - sources[s, 0], y - sources[s, 1]
        if s == a or rx * rx + ry * ry > sources[s, 5]:  # itself, or past the cutoff
            continue
        fx, fy = repulsion(ex, ey, rx, ry, sources[s, 2], sources[s, 3], sources[s, 4], p)
        ax, ay = ax + fx, ay + fy
    distance, nx, ny = wall
    push = p[7] / p[8] * float32(math.exp(-min(distance / p[8], p[11])))
    return ax + push * nx, ay + push * ny


@register_jitable
def walk_world(b, position, velocity, goal, speed, radius, others, fields, base, width, height,
               origin_x, origin_y, resolution, dt, substeps, p, scratch):  # fmt: skip
    """``substeps`` Euler steps of world ``b``'s pedestrians, in place. ``fields`` ``(K H W, 4)``
    holds each cell's distance to the walls, the wall normal and the clearance side by side (one
    cache line where three arrays cost three misses); ``scratch`` ``(B, N + M, 8)`` the sources
    (columns 0-5) and the accelerations (6, 7)."""
    n = position.shape[1]
    h = float32(dt / substeps)
    work = scratch[b]
    for _ in range(substeps):
        load_sources(b, position, velocity, others, p, work)
        for a in range(n):
            x, y = position[b, a, 0], position[b, a, 1]
            i = lookup(base, width, height, x, y, origin_x, origin_y, resolution)
            gap = max((fields[i, 0] if i >= 0 else float32(0.0)) - radius[b, a], float32(0.0))
            nx = fields[i, 1] if i >= 0 else float32(0.0)
            ny = fields[i, 2] if i >= 0 else float32(0.0)
            work[a, 6], work[a, 7] = accelerate(
                b, a, position, velocity, goal, speed, work, (gap, nx, ny), p
            )
        for a in range(n):
            vx = velocity[b, a, 0] + h * work[a, 6]
            vy = velocity[b, a, 1] + h * work[a, 7]
            cap = p[9] * speed[b, a]
            scale = min(
                cap / max(float32(math.sqrt(vx * vx + vy * vy)), float32(1e-6)), float32(1.0)
            )
            vx, vy = vx * scale, vy * scale
            mx = position[b, a, 0] + h * vx
            my = position[b, a, 1] + h * vy
            i = lookup(base, width, height, mx, my, origin_x, origin_y, resolution)
            free = (fields[i, 3] if i >= 0 else float32(0.0)) >= radius[b, a]
            if free:
                position[b, a, 0], position[b, a, 1] = mx, my
                velocity[b, a, 0], velocity[b, a, 1] = vx, vy
            else:
                velocity[b, a, 0], velocity[b, a, 1] = float32(0.0), float32(0.0)


@register_jitable
def pair_gaps(b, robot, half_length, half_width, follower, centres, radii):
    """World ``b``'s gaps from the robot's rectangle (pose ``(B, 4)`` = ``(x, y, cos, sin)``) and
    from the follower's centre ``(B, 2)`` to the rim of the nearest disc, as
    :func:`gdrl.sim.crowd.box_clearance` and :func:`gdrl.sim.crowd.disc_clearance`."""
    x, y, cos, sin = robot[b, 0], robot[b, 1], robot[b, 2], robot[b, 3]
    to_robot, to_follower = float32(math.inf), float32(math.inf)
    for n in range(centres.shape[1]):
        ox, oy = centres[b, n, 0] - x, centres[b, n, 1] - y
        ahead = abs(cos * ox + sin * oy) - half_length
        aside = abs(-sin * ox + cos * oy) - half_width
        outside = math.sqrt(max(ahead, float32(0.0)) ** 2 + max(aside, float32(0.0)) ** 2)
        signed = float32(outside) + min(max(ahead, aside), float32(0.0))
        to_robot = min(to_robot, signed - radii[b, n])
        dx, dy = centres[b, n, 0] - follower[b, 0], centres[b, n, 1] - follower[b, 1]
        to_follower = min(to_follower, float32(math.sqrt(dx * dx + dy * dy)) - radii[b, n])
    return to_robot, to_follower
