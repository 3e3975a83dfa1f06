"""The pedestrians of a :class:`~gdrl.envs.guide_dog.GuideDogEnv`: their state for all worlds,
reset, step and what the robot's sensors and bodies make of them (``env.pedestrians``)."""

from __future__ import annotations

import functools
import math

import numpy as np
import torch
from torch import Tensor

from gdrl.envs.layouts import layout_candidates, map_walkways
from gdrl.envs.placement import clear_of, first_fit
from gdrl.envs.routes import map_routes, route_point
from gdrl.sim import kernels
from gdrl.sim.crowd import (
    PedestrianConfig,
    box_clearance,
    disc_clearance,
    ray_disc_ranges,
    social_forces,
)
from gdrl.sim.people import PairBodies, hfv_integrate, orca_integrate, powerlaw_integrate
from gdrl.world.scenarios import ScenarioPool

__all__ = ["Crowd"]

_CANDIDATES = 16  # spawn or goal points drawn per pedestrian; the first acceptable is taken
_LAYOUT_CANDIDATES = 64  # the same for a layout's, whose circle or square may cross the pair
_MAX_COVER = 0.2  # the share of a map's free space the pedestrians' discs may cover
_GOAL_TIMEOUT = 40.0  # [s] a pedestrian that has not reached its goal by then draws another
# a person of a body model standing (slower than this, [m/s]) this long [s] turns back: people
# and a pair waiting for each other in a narrow corridor would otherwise wait for ever
_STUCK_SPEED, _STUCK_TIME = 0.1, 5.0
# the models that see the pair as bodies (gdrl.sim.people), and walk with them
_BODY_MODELS = {"hfv": hfv_integrate, "powerlaw": powerlaw_integrate, "orca": orca_integrate}


class Crowd:
    """``N`` pedestrians in each of ``B`` worlds of ``pool``, for the pair of ``robot`` (a
    :class:`~gdrl.sim.robot.RobotConfig`): ``position``, ``velocity``, ``goal`` ``(B, N, 2)``,
    ``speed`` (preferred) and ``radius`` ``(B, N)``.

    Spawn points are free cells at least a body's width from any obstacle. Pedestrians walk
    straight at their goals (the social force bends their paths round each other and off the
    walls), take a new goal on arrival or after ``_GOAL_TIMEOUT`` seconds, and never enter a wall:
    a move that would put a disc into an obstacle is not made.

    Goals are free cells drawn anywhere on the map, or, ``along_path``, the points of the map's
    route (its first episode's start, local targets and goal: a corridor's centre line) taken in
    turn, each pedestrian walking it in a direction of its own and turning back at its ends.
    """

    def __init__(
        self,
        cfg: PedestrianConfig,
        pool: ScenarioPool,
        worlds: int,
        device,
        robot,
        *,
        along_path: bool = False,
        backend: str = "auto",
    ) -> None:
        cfg.validate()
        self.cfg, self.pool, self.device = cfg, pool, device
        grids = pool.grids
        # [m] discs over the robot's footprint (its circumscribed circle) and the follower
        outer = math.hypot(robot.length, robot.width) / 2
        self._body_radii = torch.tensor([outer, robot.follower_radius], device=device)
        self.points, self.point_count = _free_points(grids, cfg.radius[1] + 0.05, device)
        if (self.point_count == 0).any():
            raise ValueError(
                f"env.pedestrians.radius={list(cfg.radius)} m: a map has no free cell that clear "
                "of its obstacles"
            )
        # discs may cover at most _MAX_COVER of the smallest map's free space
        free_area = float(self.point_count.min()) * grids.resolution**2
        covered = cfg.count * torch.pi * cfg.radius[1] ** 2
        if covered > _MAX_COVER * free_area:
            raise ValueError(
                f"env.pedestrians.count={cfg.count}: {covered:.1f} m^2 of pedestrians do not fit in "
                f"{free_area:.1f} m^2 of free space (at most {_MAX_COVER:.0%} of it)"
            )
        self.normal = _wall_normals(grids).to(device)
        # On the CPU numba's kernel walks each world in registers (gdrl.sim.kernels.walk); the
        # tensor code below is its reference, and runs eagerly: torch.compile made it 2.3x slower
        # on the CPU (42 ms against 18 ms for 1024 worlds of 8), the gathers not fusing.
        self._kernel = kernels.on_cpu(backend, device)
        self._integrate = functools.partial(_integrate, cfg=cfg, grids=grids, normal=self.normal)
        if cfg.model == "orca" and self._kernel:  # numba's ORCA walk: 28x the tensor code's speed
            fields = kernels.walk_fields(grids, self.normal)
            self._integrate = functools.partial(
                kernels.orca_walk, cfg=cfg, grids=grids, normal=self.normal, fields=fields
            )
        elif cfg.model in _BODY_MODELS:  # tensor code on every device
            read = functools.partial(_lookup, grids)
            self._integrate = functools.partial(
                _BODY_MODELS[cfg.model], cfg=cfg, grids=grids, lookup=read, normal=self.normal
            )
        elif self._kernel:
            fields = kernels.walk_fields(grids, self.normal)
            self._integrate = functools.partial(
                kernels.walk, cfg=cfg, grids=grids, normal=self.normal, fields=fields
            )
        b, n = worlds, cfg.count
        zeros = torch.zeros(b, n, 2, device=device)
        self.position, self.velocity, self.goal = zeros, zeros.clone(), zeros.clone()
        self.speed = torch.zeros(b, n, device=device)
        self.radius = torch.zeros(b, n, device=device)
        self.walked = torch.zeros(b, n, device=device)  # [s] since the goal was drawn
        self.still = torch.zeros(b, n, device=device)  # [s] standing without a break
        self.home = zeros.clone()  # a layout's start: people walk back to it, and across again
        self.ways = map_walkways(pool, device) if cfg.layout == "walkway" else None
        self.route = None  # along_path: (K, T, 2) the route points of each map, (K,) how many
        if along_path:
            self.route, self.route_length = map_routes(pool, device)
            self.leg = torch.zeros(b, n, dtype=torch.long, device=device)  # the goal's point
            self.direction = torch.ones(b, n, dtype=torch.long, device=device)  # +1 or -1
        # (B,) the last contacts' clearance and (B, N, 3) the poses, while the crowd has not moved
        self._gap = self._pose = None

    # -------------------------------------------------------------------------------- state
    def reset(self, mask: Tensor, map_index: Tensor, pair, state: Tensor, rng, goal=None) -> Tensor:
        """New pedestrians in the worlds of ``mask`` ``(B,)``, clear of discs over the robot and
        the follower of ``pair`` in states ``(B, 4)``, laid out round the route to the pair's
        ``goal`` ``(B, 2)`` where ``layout`` asks. Returns the worlds it drew for (see
        :func:`_rows`)."""
        rows = _rows(mask)
        keep = mask[rows].view(-1, 1)
        n = self.speed.shape[1]

        def uniform(low, high):
            return low + (high - low) * torch.rand(len(rows), n, generator=rng, device=self.device)

        radius = torch.where(keep, uniform(*self.cfg.radius), self.radius[rows])
        self.speed[rows] = torch.where(keep, uniform(*self.cfg.speed), self.speed[rows])
        self.radius[rows] = radius
        at = state[rows]
        centres = torch.stack((at[:, :2], pair.follower_pose(at)[:, :2]), dim=1)
        away = (centres, self._body_radii)
        if self.cfg.layout != "free":
            start, goal, home = self._draw_layout(
                map_index[rows], at[:, :2], goal[rows], rng, away, radius
            )
            self.home[rows] = torch.where(keep.unsqueeze(-1), home, self.home[rows])
        elif self.route is None:
            start = self._draw_points(map_index[rows], rng, away, radius)
            goal = self._draw_points(map_index[rows], rng)
        else:
            start = self._draw_points(map_index[rows], rng, away, radius)
            goal = self._start_route(rows, keep, map_index[rows], start, rng)
        where = keep.unsqueeze(-1)
        self.position[rows] = torch.where(where, start, self.position[rows])
        self.velocity[rows] = torch.where(where, 0.0, self.velocity[rows])
        self.goal[rows] = torch.where(where, goal, self.goal[rows])
        self.walked[rows] = torch.where(keep, 0.0, self.walked[rows])
        self.still[rows] = torch.where(keep, 0.0, self.still[rows])
        # the other worlds' pair and pedestrians have not moved
        if self._gap is not None:
            self._gap = self._gap.index_put((rows,), self._pair_gap(pair, at, rows))
        if self._pose is not None:
            fresh = _pose(self.position[rows], self.velocity[rows], self.goal[rows])
            self._pose = self._pose.index_put((rows,), fresh)
        return rows

    def _draw_points(self, map_index: Tensor, rng, away_from=None, radius=None) -> Tensor:
        """``(B', N, 2)`` free points of the maps ``map_index`` ``(B',)``; with ``away_from``
        (discs: centres ``(B', M, 2)``, radii ``(M,)``), the first of ``_CANDIDATES`` draws at
        least ``CLEAR_OF_PAIR`` (:mod:`gdrl.envs.placement`) plus the pedestrian's ``radius``
        ``(B', N)`` from those discs and ``APART`` from the pedestrians placed before it (the
        first draw where none is)."""
        b, n = map_index.shape[0], self.speed.shape[1]
        count = self.point_count[map_index].view(b, 1, 1)
        tries = 1 if away_from is None else _CANDIDATES
        draw = torch.rand(b, n, tries, generator=rng, device=self.device)
        index = (draw * count).long().clamp(max=self.points.shape[1] - 1)
        candidates = self.points[map_index.view(b, 1, 1), index]  # (B', N, C, 2)
        if away_from is None:
            return candidates[:, :, 0]
        return first_fit(candidates, clear_of(candidates, away_from, radius), radius)[0]

    def _draw_layout(self, map_index, start, goal, rng, away_from, radius):
        """``(B', N, 2)`` starts and goals of :func:`gdrl.envs.layouts.layout_candidates` for
        pairs from ``start`` to ``goal`` ``(B', 2)``: the first candidate whose start is clear
        of the pair (as :meth:`_draw_points`), whose goal (and a walkway's far end) is as clear
        of the pair's goal, both in free space and apart from those of the people placed
        before (a walkway's goals need not be). Where no candidate is, a free point clear of the pair and a free goal, as
        ``layout=free`` draws them. Returns the starts, goals and homes."""
        n = self.speed.shape[1]
        grids = self.pool.grids
        low = grids.origin[:2]
        high = (
            low[0] + grids.shape[1] * grids.resolution,
            low[1] + grids.shape[0] * grids.resolution,
        )
        ways = None if self.ways is None else tuple(w[map_index] for w in self.ways)
        starts, goals, homes = layout_candidates(
            self.cfg.layout, start, goal, n, _LAYOUT_CANDIDATES, self.cfg, rng, (low, high), ways
        )
        ok = self._clearance_at(map_index, starts) >= radius.unsqueeze(-1) + 0.05
        ok = ok & (self._clearance_at(map_index, goals) >= radius.unsqueeze(-1) + 0.05)
        ok = ok & clear_of(starts, away_from, radius)
        ok = ok & clear_of(goals, (goal.unsqueeze(1), away_from[1][:1]), radius)
        if self.ways is not None:  # a walkway's far end, where its person turns, too
            ok = ok & clear_of(homes, (goal.unsqueeze(1), away_from[1][:1]), radius)
        # a walkway's people share its two ends: only their starts need be apart
        chosen, first, found = first_fit(
            starts, ok, radius, None if self.ways is not None else goals
        )

        def taken(x):
            return x.gather(2, first[..., None, None].expand(-1, -1, 1, 2))[:, :, 0]

        lost = ~found.unsqueeze(-1)
        spare = self._draw_points(map_index, rng, away_from, radius)
        spare_goal = self._draw_points(map_index, rng)
        start = torch.where(lost, spare, chosen)
        return (
            start,
            torch.where(lost, spare_goal, taken(goals)),
            torch.where(lost, spare, taken(homes)),
        )

    def _clearance_at(self, map_index: Tensor, points: Tensor) -> Tensor:
        return _lookup(self.pool.grids, self.pool.grids.clearance, map_index, points)

    def step(self, dt: float, map_index: Tensor, others, rng):
        """Walks every pedestrian for ``dt`` seconds in ``substeps`` steps of their model.
        ``others``: for ``social_force`` the robot's and follower's ``(positions, velocities)``
        ``(B, M, 2)``, for the body models the pair's :class:`~gdrl.sim.people.PairBodies`."""
        cfg = self.cfg
        others = others if cfg.react_to_robot else None
        self.position, self.velocity = self._integrate(
            self.position, self.velocity, self.goal, self.speed, self.radius, map_index, others, dt
        )
        self._gap = self._pose = None  # they moved: the last contacts and poses are stale
        self.walked = self.walked + dt
        stuck = self._stuck(dt)
        if cfg.layout != "free":  # a layout's people walk back where they came from, and again
            back = ((self.goal - self.position).norm(dim=-1) < cfg.goal_radius) | stuck
            back = back.unsqueeze(-1)
            self.goal, self.home = (
                torch.where(back, self.home, self.goal),
                torch.where(back, self.goal, self.home),
            )
            return
        arrived = (self.goal - self.position).norm(dim=-1) < cfg.goal_radius
        renew = arrived | (self.walked > _GOAL_TIMEOUT) | stuck
        if self.route is None:  # new free points, drawn for the worlds that need one
            rows = _rows(renew.any(dim=-1))
            fresh = self._draw_points(map_index[rows], rng)
            goal = torch.where(renew[rows].unsqueeze(-1), fresh, self.goal[rows])
            self.goal = self.goal.index_put((rows,), goal)
        else:
            self.direction = torch.where(stuck, -self.direction, self.direction)  # turn back
            goal = self._advance_route(renew, map_index)
            self.goal = torch.where(renew.unsqueeze(-1), goal, self.goal)
        self.walked = torch.where(renew, 0.0, self.walked)

    def _stuck(self, dt: float) -> Tensor:
        """``(B, N)``: the people of a body model who have stood (slower than ``_STUCK_SPEED``)
        for ``_STUCK_TIME`` and turn back, their way shut (by the pair waiting for them, say)."""
        if self.cfg.model not in _BODY_MODELS:
            return torch.zeros_like(self.walked, dtype=torch.bool)
        slow = self.velocity.norm(dim=-1) < _STUCK_SPEED
        self.still = torch.where(slow, self.still + dt, 0.0)
        stuck = self.still >= _STUCK_TIME
        self.still = torch.where(stuck, 0.0, self.still)
        return stuck

    # ------------------------------------------------------------------------------ routes
    def _start_route(self, rows, keep, map_index, start, rng) -> Tensor:
        """Each new pedestrian of ``rows`` heads for the route point after its nearest one, in
        a random direction; returns the goals ``(B', N, 2)``."""
        route, length = self.route[map_index], self.route_length[map_index]  # (B', T, 2)
        last = (length - 1).view(-1, 1)
        gap = torch.cdist(start, route)  # (B', N, T)
        beyond = torch.arange(route.shape[1], device=self.device) >= length.view(-1, 1, 1)
        nearest = gap.masked_fill(beyond, math.inf).argmin(-1)
        coin = torch.rand(nearest.shape, generator=rng, device=self.device) < 0.5
        direction = torch.where(coin, 1, -1)
        direction = torch.where(nearest + direction > last, -1, direction)
        direction = torch.where(nearest + direction < 0, 1, direction)
        leg = (nearest + direction).clamp(min=0).minimum(last)
        self.leg[rows] = torch.where(keep, leg, self.leg[rows])
        self.direction[rows] = torch.where(keep, direction, self.direction[rows])
        return route_point(route, length, leg, direction, self.cfg.keep_right)

    def _advance_route(self, renew: Tensor, map_index: Tensor) -> Tensor:
        """The next route point of the pedestrians that ``renew`` ``(B, N)``, turning back at
        the route's ends; returns every pedestrian's route goal ``(B, N, 2)``."""
        last = (self.route_length[map_index] - 1).view(-1, 1)
        step = self.leg + self.direction
        turn = (step < 0) | (step > last)
        direction = torch.where(renew & turn, -self.direction, self.direction)
        leg = torch.where(renew, self.leg + direction, self.leg).clamp(min=0).minimum(last)
        self.leg, self.direction = leg, direction
        route, length = self.route[map_index], self.route_length[map_index]
        return route_point(route, length, leg, direction, self.cfg.keep_right)

    def walk(self, dt: float, pair, before: Tensor, after: Tensor, map_index: Tensor, rng) -> None:
        """The pedestrians' step while the pair moved from states ``before`` to ``after``
        ``(B, 4)``: the robot and follower repel them as agents moving at their mean velocity
        (the body models: the robot's rectangle, the cane and the follower's disc, as bodies)."""
        if self.cfg.model in _BODY_MODELS:
            self.step(dt, map_index, PairBodies.between(pair, before, after, dt), rng)
            return
        old, new = pair.follower_pose(torch.stack((before, after))).unbind(0)
        positions = torch.stack((after[:, :2], new[:, :2]), dim=1)
        moved = torch.stack((after[:, :2] - before[:, :2], (new - old)[:, :2]), dim=1)
        self.step(dt, map_index, (positions, moved / dt), rng)

    # ------------------------------------------------------------------------ what it meets
    def occlude(self, poses, beams, ranges, max_range: float, rows: Tensor | None = None):
        """The LiDAR ``ranges`` ``(B, R)`` of a sensor at ``poses`` ``(B, 3)`` with beam angles
        ``beams`` ``(R,)`` (its frame), cut short where a beam hits a pedestrian first; with
        ``rows``, for those worlds only (``poses`` and ``ranges`` are theirs)."""
        position, radius = self.position, self.radius
        if rows is not None:
            position, radius = position[rows], radius[rows]
        angles = beams + poses[:, 2:3]
        hits = ray_disc_ranges(poses[:, :2], angles, position, radius, max_range)
        return torch.minimum(ranges, hits)

    def clearance(self, poses: Tensor, follower_xy: Tensor, robot, rows: Tensor | None = None):
        """``(robot, follower)`` ``(B,)`` [m]: the exact gap from the robot's rectangle at
        ``poses`` ``(B, 3)`` and from the follower's disc at ``follower_xy`` ``(B, 2)`` (sizes of
        ``robot``, a :class:`~gdrl.sim.robot.RobotConfig`) to the nearest pedestrian (negative:
        touching); with ``rows``, for those worlds only (the poses are theirs)."""
        position, radius = self.position, self.radius
        if rows is not None:
            position, radius = position[rows], radius[rows]
        half = (robot.length / 2, robot.width / 2)
        if self._kernel:
            to_robot, to_centre = kernels.pair_clearance(poses, half, follower_xy, position, radius)
        else:
            to_robot = box_clearance(poses, *half, position, radius)
            to_centre = disc_clearance(follower_xy.unsqueeze(1), position, radius)
        return to_robot, to_centre - robot.follower_radius

    def contacts(self, pair, state: Tensor) -> dict[str, Tensor]:
        """``pedestrian`` (bool, the robot or follower touches one), ``pedestrian_clearance`` [m]
        (the smallest gap from either body) and each body's own gap,
        ``robot_pedestrian_clearance`` and ``follower_pedestrian_clearance`` [m], ``(B,)`` each,
        for pair states ``(B, 4)``."""
        robot, follower = self._body_gaps(pair, state)
        gap = self._gap = torch.minimum(robot, follower)
        return {
            "pedestrian": gap < 0,
            "pedestrian_clearance": gap,
            "robot_pedestrian_clearance": robot,
            "follower_pedestrian_clearance": follower,
        }

    def _body_gaps(self, pair, state: Tensor, rows: Tensor | None = None):
        """``(robot, follower)``: each body of ``pair`` in ``state``'s gap to the nearest
        pedestrian; with ``rows``, of those worlds only (``state`` is theirs)."""
        follower_xy = pair.follower_pose(state)[:, :2]
        return self.clearance(state[:, :3], follower_xy, pair.robot, rows)

    def _pair_gap(self, pair, state: Tensor, rows: Tensor | None = None) -> Tensor:
        """The smallest gap from either body of ``pair`` in ``state`` to a pedestrian."""
        return torch.minimum(*self._body_gaps(pair, state, rows))

    def truth(self, pair, state: Tensor) -> dict[str, Tensor]:
        """The ground truth the env outputs: ``pedestrian_pose`` ``(B, N, 3)``,
        ``pedestrian_velocity`` ``(B, N, 2)`` and ``pedestrian_clearance`` ``(B, 1)``."""
        # the step's contacts hold it (a reset updates its worlds' share), unless they moved since
        gap = (
            self._gap
            if self._gap is not None
            else self.contacts(pair, state)["pedestrian_clearance"]
        )
        return {
            "pedestrian_pose": self.pose(),
            "pedestrian_velocity": self.velocity.clone(),
            "pedestrian_clearance": gap.unsqueeze(-1),
        }

    def relative(self, state: Tensor, speed: Tensor) -> Tensor:
        """``(B, N, 4)``: each pedestrian's position and its velocity relative to the robot's
        (moving at ``speed`` ``(B,)`` along its heading), both in the robot frame."""
        cos, sin = torch.cos(state[:, 2:3]), torch.sin(state[:, 2:3])
        heading = torch.cat((cos, sin), dim=-1)

        def rotate(v):  # world -> robot frame (x ahead, y left)
            return torch.stack(
                (cos * v[..., 0] + sin * v[..., 1], -sin * v[..., 0] + cos * v[..., 1]), dim=-1
            )

        offset = self.position - state[:, None, :2]
        velocity = self.velocity - (speed.unsqueeze(-1) * heading).unsqueeze(1)
        return torch.cat((rotate(offset), rotate(velocity)), dim=-1)

    def pose(self) -> Tensor:
        """``(B, N, 3)``: position and heading (of the velocity; along the goal when still)."""
        if self._pose is None:
            self._pose = _pose(self.position, self.velocity, self.goal)
        return self._pose


def _pose(position: Tensor, velocity: Tensor, goal: Tensor) -> Tensor:
    """``(..., 3)``: ``position`` and the heading of ``velocity``, or towards ``goal`` when still."""
    moving = velocity.norm(dim=-1) > 1e-6
    towards = torch.where(moving.unsqueeze(-1), velocity, goal - position)
    heading = torch.atan2(towards[..., 1], towards[..., 0])
    return torch.cat((position, heading.unsqueeze(-1)), dim=-1)


def _rows(mask: Tensor) -> Tensor:
    """The worlds to draw for when ``mask`` ``(B,)`` asks for some: on the CPU only those of
    ``mask`` (reading which they are is free there, as the LiDAR's compaction is), elsewhere all
    of them (the caller masks), without a host sync."""
    if mask.device.type == "cpu":
        return mask.nonzero()[:, 0]
    return torch.arange(len(mask), device=mask.device)


def _integrate(
    position, velocity, goal, speed, radius, map_index, others, dt, *, cfg, grids, normal
):
    """``substeps`` explicit Euler steps of the social force for all worlds: the new
    ``(position, velocity)``. A move that would put a disc into an obstacle is not made."""
    h = dt / cfg.substeps
    cap = (cfg.max_speed_factor * speed).unsqueeze(-1)
    for _ in range(cfg.substeps):  # a few integration steps for all worlds at once
        accel = social_forces(
            position,
            velocity,
            goal,
            speed,
            cfg,
            others=others,
            wall_distance=(_lookup(grids, grids.distance, map_index, position) - radius).clamp_min(
                0
            ),
            wall_normal=_lookup(grids, normal, map_index, position),
        )
        velocity = velocity + h * accel
        velocity = velocity * (cap / velocity.norm(dim=-1, keepdim=True).clamp_min(1e-6)).clamp(
            max=1.0
        )
        moved = position + h * velocity
        # the clearance bounds every point of a cell, so a disc within it is in free space
        blocked = (_lookup(grids, grids.clearance, map_index, moved) < radius).unsqueeze(-1)
        position = torch.where(blocked, position, moved)
        velocity = torch.where(blocked, 0.0, velocity)
    return position, velocity


def _lookup(grids, field: Tensor, map_index: Tensor, points: Tensor) -> Tensor:
    """``field`` ``(K, H, W, ...)`` at ``points`` ``(B, N, 2)``, nearest cell; 0 off the map."""
    index, inside = grids.flat_index(map_index, points)
    flat = field.reshape(-1, *field.shape[3:])
    values = flat[index]
    inside = inside.view(*inside.shape, *([1] * (values.dim() - inside.dim())))
    return torch.where(inside, values, torch.zeros_like(values))


def _free_points(grids, clearance: float, device) -> tuple[Tensor, Tensor]:
    """Per map, the centres of the cells whose every point is at least ``clearance`` from any
    obstacle: ``(K, M, 2)`` padded, and their counts ``(K,)``."""
    distance = grids.clearance.cpu().numpy()
    res, (ox, oy) = grids.resolution, grids.origin
    per_map = []
    for d in distance:  # once per map, when the env is built
        rows, cols = np.nonzero(d >= clearance)
        per_map.append(np.stack((ox + (cols + 0.5) * res, oy + (rows + 0.5) * res), axis=-1))
    width = max(1, max(len(p) for p in per_map))
    points = np.zeros((len(per_map), width, 2), dtype=np.float32)
    for k, p in enumerate(per_map):
        points[k, : len(p)] = p
    counts = torch.tensor([len(p) for p in per_map], device=device)
    return torch.as_tensor(points, device=device), counts


def _wall_normals(grids) -> Tensor:
    """``(K, H, W, 2)``: the unit gradient of each map's distance field (away from walls)."""
    distance = grids.distance.cpu().numpy().astype(np.float64)
    d_row, d_col = np.gradient(distance, grids.resolution, axis=(1, 2))
    normal = np.stack((d_col, d_row), axis=-1)  # (x, y): columns are x, rows are y
    norm = np.linalg.norm(normal, axis=-1, keepdims=True)
    return torch.as_tensor(normal / np.maximum(norm, 1e-9), dtype=torch.float32)
