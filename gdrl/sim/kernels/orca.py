"""ORCA's walk (:func:`gdrl.sim.people.orca.orca_integrate`), one world at a time.

The same steps as the tensor code, in float32: each person's way round the pair's discs and the
others (:func:`gdrl.sim.people.heading.way_round`), ORCA's half-planes for the nearest wall, the
pair's discs and the others, RVO2's incremental linear program, and the move refused, slid
along the wall or made. Every person's new velocity is found from the same old state (a
synchronous update, as the tensor code), and a move is checked against where each other person
stood and both places they may go. ``p`` holds the constants in the order of
:func:`gdrl.sim.kernels.orca_parameters`.
"""

from __future__ import annotations

import math

from numba import float32
from numba.extending import register_jitable

from gdrl.sim.kernels.walls import wall_gap

EPSILON = float32(1e-5)  # RVO_EPSILON
WALL_REACH = float32(0.99)  # as gdrl.sim.people.orca.WALL_REACH
# p: time_horizon, obstacle_horizon, wall_horizon, neighbour_distance, body_margin,
#    horizon_distance, reaction_time, max_speed_factor, step
T_HORIZON, T_OBSTACLE, T_WALL, NEIGHBOUR, MARGIN, D_MAX, REACTION, SPEED_FACTOR, STEP = range(9)


@register_jitable
def meeting_time(ox, oy, rx, ry, reach):
    """How soon discs at offset ``(ox, oy)`` (``x_i - x_j``) moving at ``(rx, ry)`` (``v_i -
    v_j``) with radii summing to ``reach`` touch: inf if never, 0 if within reach and closing."""
    a = rx * rx + ry * ry
    b = ox * rx + oy * ry
    c = ox * ox + oy * oy - reach * reach
    if c <= 0:  # within reach: met at once if closing (touching exactly: as never met)
        return float32(0.0) if c < 0 and b < 0 else float32(math.inf)
    d = b * b - a * c
    if d > 0 and b < 0 and a > 1e-12:
        return (-b - math.sqrt(d)) / a
    return float32(math.inf)


@register_jitable
def way_round(b, i, position, velocity, speed, radius, goal, discs, turns, p):
    """Person ``i``'s heading and pace round the pair's ``discs`` ``(B, P, 5)`` (centre, radius,
    velocity) and the others; ``turns`` the directions, straightest first. The best way with
    the pair at the margin, else (less room than the person's radius) the best at touching."""
    x, y = position[b, i, 0], position[b, i, 1]
    gx, gy = goal[b, i, 0] - x, goal[b, i, 1] - y
    distance = math.sqrt(gx * gx + gy * gy)
    alpha0 = math.atan2(gy, gx)
    s = speed[b, i]
    horizon = min(distance, p[D_MAX])
    inf = float32(math.inf)
    best, best_free, hx, hy = inf, float32(0.0), float32(1.0), float32(0.0)  # at the margin
    tight, tight_free, tx, ty = inf, float32(0.0), float32(1.0), float32(0.0)  # at touching
    for k in range(turns.shape[0]):
        # no way turned by theta misses the goal by less than horizon^2 sin^2(theta) (at
        # f = horizon cos(theta)): a way that cannot beat the best so far is not looked at
        bound = horizon * horizon * math.sin(turns[k]) ** 2
        if best <= bound and tight <= bound:
            continue
        ex, ey = math.cos(alpha0 + turns[k]), math.sin(alpha0 + turns[k])
        wx, wy = s * ex, s * ey
        others = inf
        for j in range(position.shape[1]):
            if j != i:
                t = meeting_time(x - position[b, j, 0], y - position[b, j, 1],
                                 wx - velocity[b, j, 0], wy - velocity[b, j, 1],
                                 radius[b, i] + radius[b, j])  # fmt: skip
                others = min(others, t)
        kept, touching = others, others
        for q in range(discs.shape[1]):
            ox, oy = x - discs[b, q, 0], y - discs[b, q, 1]
            rx, ry = wx - discs[b, q, 3], wy - discs[b, q, 4]
            reach = radius[b, i] + discs[b, q, 2]
            kept = min(kept, meeting_time(ox, oy, rx, ry, reach + p[MARGIN]))
            touching = min(touching, meeting_time(ox, oy, rx, ry, reach))
        cos = math.cos(turns[k])
        free = min(s * kept, horizon)
        miss = horizon * horizon + free * free - 2 * horizon * free * cos
        if miss < best:  # the first of equals: the straightest
            best, best_free, hx, hy = miss, free, ex, ey
        free = min(s * touching, horizon)
        miss = horizon * horizon + free * free - 2 * horizon * free * cos
        if miss < tight:
            tight, tight_free, tx, ty = miss, free, ex, ey
    if best_free < radius[b, i] and discs.shape[1] > 0:
        best_free, hx, hy = tight_free, tx, ty
    pace = min(s, best_free / p[REACTION])
    return hx * pace, hy * pace


@register_jitable
def orca_line(ox, oy, vx, vy, ux, uy, reach, horizon, step, share, lines, m):
    """ORCA's half-plane for a person at ``-offset`` from a body (``offset`` = body minus
    person) moving at ``(vx, vy)`` against the body's ``(ux, uy)``, into ``lines[m]`` (point,
    direction), as :func:`gdrl.sim.people.orca.orca_lines`."""
    rx, ry = vx - ux, vy - uy
    dist_sq = ox * ox + oy * oy
    reach_sq = reach * reach
    if dist_sq <= reach_sq:  # already touching: the cut-off circle of one substep
        wx, wy = rx - ox / step, ry - oy / step
        w_len = max(math.sqrt(wx * wx + wy * wy), float32(1e-12))
        nx, ny = wx / w_len, wy / w_len
        dx, dy = ny, -nx
        cx, cy = (reach / step - w_len) * nx, (reach / step - w_len) * ny
    else:
        wx, wy = rx - ox / horizon, ry - oy / horizon
        w_sq = wx * wx + wy * wy
        along = wx * ox + wy * oy
        if along < 0 and along * along > reach_sq * w_sq:  # the cut-off circle
            w_len = max(math.sqrt(w_sq), float32(1e-12))
            nx, ny = wx / w_len, wy / w_len
            dx, dy = ny, -nx
            cx, cy = (reach / horizon - w_len) * nx, (reach / horizon - w_len) * ny
        else:  # a leg of the cone
            leg = math.sqrt(max(dist_sq - reach_sq, float32(0.0)))
            if ox * wy - oy * wx > 0:
                dx, dy = ox * leg - oy * reach, ox * reach + oy * leg
            else:
                dx, dy = -(ox * leg + oy * reach), -(-ox * reach + oy * leg)
            dx, dy = dx / max(dist_sq, float32(1e-12)), dy / max(dist_sq, float32(1e-12))
            dot = rx * dx + ry * dy
            cx, cy = dot * dx - rx, dot * dy - ry
    lines[m, 0], lines[m, 1] = vx + share * cx, vy + share * cy
    lines[m, 2], lines[m, 3] = dx, dy


@register_jitable
def on_line(lines, i, cap, px, py):
    """RVO2's ``linearProgram1``: the point of line ``i`` nearest ``(px, py)`` within the speed
    circle and lines ``0..i-1``'s half-planes; and whether there is one."""
    lx, ly, dx, dy = lines[i, 0], lines[i, 1], lines[i, 2], lines[i, 3]
    dot = lx * dx + ly * dy
    disc = dot * dot + cap * cap - (lx * lx + ly * ly)
    root = math.sqrt(max(disc, float32(0.0)))
    t_left, t_right = -dot - root, -dot + root
    met = disc >= 0
    for j in range(i):
        denominator = dx * lines[j, 3] - dy * lines[j, 2]
        numerator = lines[j, 2] * (ly - lines[j, 1]) - lines[j, 3] * (lx - lines[j, 0])
        if abs(denominator) <= EPSILON:
            if numerator < 0:
                met = False
            continue
        t = numerator / denominator
        if denominator >= 0:
            t_right = min(t_right, t)
        else:
            t_left = max(t_left, t)
    met = met and t_left <= t_right
    along = min(max(dx * (px - lx) + dy * (py - ly), t_left), t_right)
    return lx + along * dx, ly + along * dy, met


@register_jitable
def linear_program(lines, count, cap, px, py):
    """RVO2's ``linearProgram2`` over the first ``count`` ``lines``: the velocity nearest the
    preferred ``(px, py)``, no faster than ``cap``; at the first line that cannot be met, the
    velocity found before it."""
    norm = math.sqrt(px * px + py * py)
    scale = min(cap / max(norm, float32(1e-12)), float32(1.0))
    vx, vy = px * scale, py * scale
    for i in range(count):
        if lines[i, 2] * (lines[i, 1] - vy) - lines[i, 3] * (lines[i, 0] - vx) > 0:
            fx, fy, met = on_line(lines, i, cap, px, py)
            if not met:
                return vx, vy
            vx, vy = fx, fy
    return vx, vy


@register_jitable
def body_gaps(b, x, y, bodies, geometry):
    """The gaps from the point ``(x, y)`` to the pair's robot rectangle, cane segment and
    follower disc of world ``b`` (``bodies`` ``(B, 8)``: robot x, y, cos, sin, hitch x, y,
    follower x, y; ``geometry``: half length, half width, follower radius), as
    :func:`gdrl.sim.people.bodies.nearest` (signed for the rectangle)."""
    ox, oy = x - bodies[b, 0], y - bodies[b, 1]
    cos, sin = bodies[b, 2], bodies[b, 3]
    ahead = abs(cos * ox + sin * oy) - geometry[0]
    aside = abs(-sin * ox + cos * oy) - geometry[1]
    outside = math.sqrt(max(ahead, float32(0.0)) ** 2 + max(aside, float32(0.0)) ** 2)
    box = outside + min(max(ahead, aside), float32(0.0))
    ax, ay = bodies[b, 6] - bodies[b, 4], bodies[b, 7] - bodies[b, 5]
    px, py = x - bodies[b, 4], y - bodies[b, 5]
    t = min(max((px * ax + py * ay) / max(ax * ax + ay * ay, float32(1e-12)), float32(0.0)), 1.0)
    cane = math.sqrt((px - t * ax) ** 2 + (py - t * ay) ** 2)
    fx, fy = x - bodies[b, 6], y - bodies[b, 7]
    return float32(box), float32(cane), float32(math.sqrt(fx * fx + fy * fy) - geometry[2])


@register_jitable
def free_move(b, i, nx, ny, position, radius, work, bodies, geometry, clearance):
    """Whether person ``i`` may move to ``(nx, ny)``: its disc out of the walls (``clearance``,
    the exact gap there),
    and no overlap deepened with a body of the pair or with another person where they stood or
    at either place they may go (``work[j, 8:12]``)."""
    if clearance < radius[b, i]:
        return False
    x, y = position[b, i, 0], position[b, i, 1]
    for j in range(position.shape[1]):
        if j == i:
            continue
        reach = radius[b, i] + radius[b, j]
        now = math.sqrt((x - position[b, j, 0]) ** 2 + (y - position[b, j, 1]) ** 2) - reach
        for tx, ty in ((position[b, j, 0], position[b, j, 1]), (work[j, 8], work[j, 9]),
                       (work[j, 10], work[j, 11])):  # fmt: skip
            gap = math.sqrt((nx - tx) ** 2 + (ny - ty) ** 2) - reach
            if gap < 0 and gap < now:
                return False
    if bodies.shape[1] > 0:
        before = body_gaps(b, x, y, bodies, geometry)
        after = body_gaps(b, nx, ny, bodies, geometry)
        for k in range(3):
            if after[k] - radius[b, i] < 0 and after[k] < before[k]:
                return False
    return True


@register_jitable
def new_velocity(b, i, position, velocity, goal, speed, radius, discs, wall, turns, p, lines):
    """Person ``i``'s ORCA velocity from the old state; ``wall`` = (gap, normal x, y)."""
    x, y = position[b, i, 0], position[b, i, 1]
    h = p[STEP]
    gx, gy = goal[b, i, 0] - x, goal[b, i, 1] - y
    distance = max(math.sqrt(gx * gx + gy * gy), float32(1e-6))
    s = min(speed[b, i], distance / h)
    ax, ay = way_round(b, i, position, velocity, speed, radius, goal, discs, turns, p)
    norm = math.sqrt(ax * ax + ay * ay)
    pace = min(norm, s)
    norm = max(norm, float32(1e-9))
    px, py = ax / norm * pace, ay / norm * pace
    cap = p[SPEED_FACTOR] * speed[b, i]
    vx, vy = velocity[b, i, 0], velocity[b, i, 1]
    gap, wx, wy = wall
    gap = max(gap, -WALL_REACH * cap * p[T_WALL])  # a half-plane the speed circle reaches
    m = 0
    if gap < cap * p[T_WALL]:
        lines[m, 0], lines[m, 1] = -(gap / p[T_WALL]) * wx, -(gap / p[T_WALL]) * wy
        lines[m, 2], lines[m, 3] = wy, -wx
        m += 1
    for q in range(discs.shape[1]):
        ox, oy = discs[b, q, 0] - x, discs[b, q, 1] - y
        reach = radius[b, i] + discs[b, q, 2]
        if math.sqrt(ox * ox + oy * oy) < p[NEIGHBOUR] + reach:
            orca_line(ox, oy, vx, vy, discs[b, q, 3], discs[b, q, 4], reach, p[T_OBSTACLE], h,
                      float32(1.0), lines, m)  # fmt: skip
            m += 1
    for j in range(position.shape[1]):
        ox, oy = position[b, j, 0] - x, position[b, j, 1] - y
        reach = radius[b, i] + radius[b, j]
        if j != i and math.sqrt(ox * ox + oy * oy) < p[NEIGHBOUR] + reach:
            orca_line(ox, oy, vx, vy, velocity[b, j, 0], velocity[b, j, 1], reach, p[T_HORIZON],
                      h, float32(0.5), lines, m)  # fmt: skip
            m += 1
    return linear_program(lines, m, cap, px, py)


@register_jitable
def orca_world(b, position, velocity, goal, speed, radius, discs, bodies, geometry, fields, base,
               width, height, origin, substeps, turns, p, lines, work):  # fmt: skip
    """``substeps`` ORCA steps of world ``b``'s people, in place; ``origin`` = (x, y,
    resolution); ``lines`` ``(M, 4)`` and ``work`` ``(N, 12)`` scratch."""
    n, h = position.shape[1], p[STEP]
    for _ in range(substeps):
        for i in range(n):
            x, y = position[b, i, 0], position[b, i, 1]
            clear, nx, ny = wall_gap(x, y, base, width, height, origin, fields)
            wall = (clear - radius[b, i], nx, ny)
            vx, vy = new_velocity(b, i, position, velocity, goal, speed, radius, discs, wall,
                                  turns, p, lines)  # fmt: skip
            inward = min(vx * nx + vy * ny, float32(0.0))
            sx, sy = vx - inward * nx, vy - inward * ny
            work[i, 0], work[i, 1], work[i, 2], work[i, 3] = vx, vy, sx, sy
            work[i, 8], work[i, 9] = x + h * vx, y + h * vy
            work[i, 10], work[i, 11] = x + h * sx, y + h * sy
        for i in range(n):
            chosen_x, chosen_y = float32(0.0), float32(0.0)
            for k in range(2):  # the move, then the slide
                tx, ty = work[i, 8 + 2 * k], work[i, 9 + 2 * k]
                clear = wall_gap(tx, ty, base, width, height, origin, fields)[0]
                if free_move(b, i, tx, ty, position, radius, work, bodies, geometry, clear):
                    chosen_x, chosen_y = work[i, 2 * k], work[i, 2 * k + 1]
                    break
            work[i, 4], work[i, 5] = chosen_x, chosen_y
        for i in range(n):
            velocity[b, i, 0], velocity[b, i, 1] = work[i, 4], work[i, 5]
            position[b, i, 0] += h * work[i, 4]
            position[b, i, 1] += h * work[i, 5]
