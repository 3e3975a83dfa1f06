"""Optimal reciprocal collision avoidance (``env.pedestrians.model=orca``), batched over worlds
and people, with the guide pair's bodies as agents that do not avoid.

J. van den Berg, S. J. Guy, M. Lin and D. Manocha, "Reciprocal n-body collision avoidance",
Robotics Research (ISRR 2009), Springer 2011; the reference library is RVO2 (``pyrvo`` on PyPI
binds it, one scene at a time). Each person picks, every substep, the velocity nearest their
preferred one (towards the goal at their preferred speed, no faster than ``max_speed_factor``
times it) that keeps them out of every other body's velocity obstacle for ``time_horizon``
seconds: a half-plane per body, found by RVO2's incremental linear program. Another person takes
half the avoiding (reciprocity); the pair's bodies, which do not run ORCA, none: a person keeps
clear of them alone, within ``obstacle_horizon``. The nearest wall (from the map's distance
field) is a half-plane too: a person does not reach it within ``wall_horizon``.

gdrl writes the program as tensor code, every person at once and a loop over the constraints
(never over worlds or people), so the model runs on any device; on the CPU numba's twin
(:mod:`gdrl.sim.kernels.orca`, ``env.backend=auto``) walks each world in registers: one env
step of 1024 worlds of 8 in 10.5 ms against the tensor code's 293 ms (28x; 30x in a second
run). Two simplifications, both named: the pair is a few discs (:func:`gdrl.sim.people.powerlaw.pair_discs`: two cover the
robot's rectangle, the cane is points closer than a person is wide, and the follower's disc);
and where no velocity meets every half-plane (a crowd denser than gdrl's worlds), RVO2's
three-dimensional program (least violation) is not run: the person keeps the velocity that met
the half-planes before the first one that failed, and the move rule of
:func:`gdrl.sim.people.walk.deepens_overlap` keeps bodies apart.

CrowdNav (Chen et al., ICRA 2019) simulates its people with RVO2 at these defaults: a 5 s
horizon for agents and obstacles and 10 m of neighbourhood.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from gdrl.sim.people.heading import way_round
from gdrl.sim.people.powerlaw import pair_discs
from gdrl.sim.people.walk import deepens_overlap
from gdrl.sim.people.walls import wall_gaps

__all__ = [
    "ORCAConfig",
    "linear_program",
    "orca_integrate",
    "orca_lines",
    "orca_velocities",
    "wall_line",
]

EPSILON = 1e-5  # RVO_EPSILON: lines closer to parallel than this are parallel
WALL_REACH = 0.99  # the share of the speed cap a person may step back from a wall at


@dataclass
class ORCAConfig:
    """``env.pedestrians.orca``: ORCA's horizons and reach (CrowdNav's ORCA people's: 5 s and
    10 m, no cap on the neighbours' count), the wall's horizon and the way round (gdrl's)."""

    time_horizon: float = 5.0  # [s] avoid other people's velocity obstacles this far ahead
    obstacle_horizon: float = 5.0  # [s] the same for the pair's bodies
    # [s] the nearest wall is a half-plane: approach it no faster than its gap over this. RVO2
    # cuts a truncated cone per wall segment; one half-plane for the nearest wall point at 5 s
    # held people walking past a corner to a fifth of its gap per second (0.15 m/s at 0.75 m)
    wall_horizon: float = 1.0
    neighbour_distance: float = 10.0  # [m] bodies farther than this are ignored
    # the way round the pair (gdrl.sim.people.heading; Moussaïd, Helbing & Theraulaz 2011)
    body_margin: float = 0.3  # [m] kept from the pair's bodies beyond touching
    field_of_view: float = 150.0  # [deg] 2 phi, the directions looked over (ibid.: phi = 75 deg)
    directions: int = 31  # [count] looked at within it, 5 deg apart
    horizon_distance: float = 10.0  # [m] d_max, how far ahead a person looks (ibid.)
    reaction_time: float = 0.5  # [s] tau: a person walks no faster than f / tau (ibid.)

    def validate(self, prefix: str = "env.pedestrians.orca") -> None:
        if self.body_margin < 0:
            raise ValueError(f"{prefix}.body_margin must be >= 0, got {self.body_margin}")
        if not 0 < self.field_of_view <= 360:
            raise ValueError(
                f"{prefix}.field_of_view must be in (0, 360], got {self.field_of_view}"
            )
        if self.directions < 1:
            raise ValueError(f"{prefix}.directions must be >= 1, got {self.directions}")
        for name in ("time_horizon", "obstacle_horizon", "wall_horizon", "neighbour_distance",
                     "horizon_distance", "reaction_time"):  # fmt: skip
            if not getattr(self, name) > 0:
                raise ValueError(f"{prefix}.{name} must be > 0, got {getattr(self, name)}")


def _det(a: Tensor, b: Tensor) -> Tensor:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def orca_lines(
    offset: Tensor, velocity: Tensor, other_velocity: Tensor, reach: Tensor, horizon: float,
    step: float, share: float,
) -> tuple[Tensor, Tensor]:  # fmt: skip
    """ORCA's half-plane of velocities for a person at ``-offset`` from a body (``offset``
    ``(..., 2)`` = the body minus the person), both moving (``velocity``, ``other_velocity``),
    radii summing to ``reach`` ``(...)``: ``(point, direction)`` ``(..., 2)``, the valid side
    left of the direction. ``share`` of the avoiding is the person's (1/2 between people, 1 for
    a body that does not avoid); ``step`` [s] is the substep, the horizon of a body already
    touching (RVO2's ``Agent::computeNewVelocity``)."""
    relative = velocity - other_velocity
    dist_sq = offset.square().sum(-1)
    reach_sq = reach.square()
    w = relative - offset / horizon  # from the cut-off circle's centre to the relative velocity
    w_sq = w.square().sum(-1)
    along = (w * offset).sum(-1)
    w_len = w_sq.sqrt().clamp_min(1e-12)
    unit_w = w / w_len.unsqueeze(-1)
    # the cut-off circle is the nearest part of the obstacle's boundary
    circle_dir = torch.stack((unit_w[..., 1], -unit_w[..., 0]), dim=-1)
    circle_u = (reach / horizon - w_len).unsqueeze(-1) * unit_w
    # else a leg of the cone
    leg = (dist_sq - reach_sq).clamp_min(0).sqrt()
    x, y = offset[..., 0], offset[..., 1]
    left = torch.stack((x * leg - y * reach, x * reach + y * leg), dim=-1)
    right = -torch.stack((x * leg + y * reach, -x * reach + y * leg), dim=-1)
    leg_dir = torch.where((_det(offset, w) > 0).unsqueeze(-1), left, right)
    leg_dir = leg_dir / dist_sq.clamp_min(1e-12).unsqueeze(-1)
    leg_u = (relative * leg_dir).sum(-1, keepdim=True) * leg_dir - relative
    on_circle = ((along < 0) & (along.square() > reach_sq * w_sq)).unsqueeze(-1)
    direction = torch.where(on_circle, circle_dir, leg_dir)
    u = torch.where(on_circle, circle_u, leg_u)
    # already touching: the cut-off circle of one substep
    w_now = relative - offset / step
    now_len = w_now.norm(dim=-1).clamp_min(1e-12)
    unit_now = w_now / now_len.unsqueeze(-1)
    touching = (dist_sq <= reach_sq).unsqueeze(-1)
    now_dir = torch.stack((unit_now[..., 1], -unit_now[..., 0]), dim=-1)
    direction = torch.where(touching, now_dir, direction)
    u = torch.where(touching, (reach / step - now_len).unsqueeze(-1) * unit_now, u)
    return velocity + share * u, direction


def linear_program(
    point: Tensor, direction: Tensor, active: Tensor, max_speed: Tensor, preferred: Tensor
) -> Tensor:
    """RVO2's ``linearProgram2`` for every person at once: the velocity ``(..., 2)`` nearest
    ``preferred`` ``(..., 2)``, no faster than ``max_speed`` ``(...)``, on the valid side of each
    ``active`` ``(..., M)`` line (``point``, ``direction`` ``(..., M, 2)``), the lines taken in
    order; where line ``i`` cannot be met with those before it, the velocity found before it."""
    speed = preferred.norm(dim=-1, keepdim=True)
    result = preferred * (max_speed.unsqueeze(-1) / speed.clamp_min(1e-12)).clamp(max=1.0)
    failed = torch.zeros_like(max_speed, dtype=torch.bool)
    for i in range(point.shape[-2]):  # the constraints, in order (RVO2's incremental program)
        p_i, d_i = point[..., i, :], direction[..., i, :]
        violated = active[..., i] & (_det(d_i, p_i - result) > 0) & ~failed
        found, met = _on_line(point[..., :i, :], direction[..., :i, :], active[..., :i], p_i, d_i,
                              max_speed, preferred)  # fmt: skip
        result = torch.where((violated & met).unsqueeze(-1), found, result)
        failed = failed | (violated & ~met)
    return result


def _on_line(points, directions, active, p_i, d_i, max_speed, preferred):
    """RVO2's ``linearProgram1``: the point of line ``(p_i, d_i)`` nearest ``preferred`` within
    the speed circle and the earlier lines' half-planes, and whether there is one."""
    dot = (p_i * d_i).sum(-1)
    discriminant = dot.square() + max_speed.square() - p_i.square().sum(-1)
    root = discriminant.clamp_min(0).sqrt()
    t_left, t_right = -dot - root, -dot + root
    if points.shape[-2] == 0:  # the first line: the speed circle alone
        along = (d_i * (preferred - p_i)).sum(-1).clamp(t_left, t_right)
        return p_i + along.unsqueeze(-1) * d_i, discriminant >= 0
    denominator = _det(d_i.unsqueeze(-2), directions)  # (..., i)
    numerator = _det(directions, p_i.unsqueeze(-2) - points)
    parallel = denominator.abs() <= EPSILON
    blocked = (active & parallel & (numerator < 0)).any(-1)
    t = numerator / torch.where(parallel, 1.0, denominator)
    right = active & ~parallel & (denominator >= 0)
    left = active & ~parallel & (denominator < 0)
    t_right = torch.minimum(t_right, torch.where(right, t, torch.inf).amin(-1))
    t_left = torch.maximum(t_left, torch.where(left, t, -torch.inf).amax(-1))
    met = (discriminant >= 0) & ~blocked & (t_left <= t_right)
    along = (d_i * (preferred - p_i)).sum(-1)
    along = torch.minimum(torch.maximum(along, t_left), t_right)
    return p_i + along.unsqueeze(-1) * d_i, met


def wall_line(gap: Tensor, normal: Tensor, horizon: float) -> tuple[Tensor, Tensor]:
    """The half-plane of velocities that do not reach a wall ``gap`` ``(...)`` [m] away along
    ``-normal`` ``(..., 2)`` within ``horizon``: ``v . normal >= -gap / horizon``."""
    point = -(gap / horizon).unsqueeze(-1) * normal
    return point, torch.stack((normal[..., 1], -normal[..., 0]), dim=-1)


def orca_velocities(position, velocity, goal, speed, radius, bodies, walls, *, cfg, step):
    """The new velocity ``(B, N, 2)`` of every person (``cfg`` a
    :class:`~gdrl.sim.crowd.PedestrianConfig`; ``walls`` = the gap to the nearest wall and the
    normal away from it, ``(B, N)`` and ``(B, N, 2)``; ``step`` the substep [s])."""
    orca, cap = cfg.orca, cfg.max_speed_factor * speed
    to_goal = goal - position
    distance = to_goal.norm(dim=-1, keepdim=True).clamp_min(1e-6)
    # at the preferred speed, slower in the last step before the goal (RVO2's examples)
    preferred = to_goal / distance * torch.minimum(speed.unsqueeze(-1), distance / step)
    discs = None if bodies is None else pair_discs(bodies)
    # the way round the pair's bodies and the others, no faster than that
    aside = way_round(position, goal, speed, radius, None if discs is None else discs[:3], orca,
                      velocity)  # fmt: skip
    pace = torch.minimum(aside.norm(dim=-1, keepdim=True), preferred.norm(dim=-1, keepdim=True))
    preferred = aside / aside.norm(dim=-1, keepdim=True).clamp_min(1e-9) * pace
    n = position.shape[1]
    gap, normal = walls
    # stepping back out of the slack no faster than the speed cap: a half-plane the speed
    # circle reaches, so that the program does not fail at its first line and drop the rest
    gap = gap.maximum(-WALL_REACH * cap * orca.wall_horizon)
    points, directions = wall_line(gap, normal, orca.wall_horizon)
    near = (gap < cap * orca.wall_horizon)[..., None]
    lines = [(points.unsqueeze(2), directions.unsqueeze(2), near)]
    if discs is not None:  # the pair's bodies, which do not avoid: the person does it all
        centres, radii, body_velocity, _ = discs
        offset = centres.unsqueeze(1) - position.unsqueeze(2)  # (B, N, P, 2)
        reach = radius.unsqueeze(-1) + radii
        line = orca_lines(offset, velocity.unsqueeze(2), body_velocity.unsqueeze(1), reach,
                          orca.obstacle_horizon, step, 1.0)  # fmt: skip
        lines.append((*line, offset.norm(dim=-1) < orca.neighbour_distance + reach))
    offset = position.unsqueeze(1) - position.unsqueeze(2)  # (B, N, N, 2): j minus i
    reach = radius.unsqueeze(2) + radius.unsqueeze(1)
    line = orca_lines(offset, velocity.unsqueeze(2), velocity.unsqueeze(1), reach,
                      orca.time_horizon, step, 0.5)  # fmt: skip
    others = ~torch.eye(n, dtype=torch.bool, device=position.device)
    lines.append((*line, others & (offset.norm(dim=-1) < orca.neighbour_distance + reach)))
    point, direction, active = (torch.cat(parts, dim=2) for parts in zip(*lines, strict=False))
    return linear_program(point, direction, active, cap, preferred)


def orca_integrate(
    position, velocity, goal, speed, radius, map_index, bodies, dt, *, cfg, grids, lookup,
    normal,
):  # fmt: skip
    """``cfg.substeps`` ORCA steps for all worlds (arguments as
    :func:`gdrl.sim.people.hfv.hfv_integrate`): the new ``(position, velocity)``. ORCA sets
    velocities, not accelerations; moves are refused as :func:`~gdrl.sim.people.walk.euler_walk`
    refuses them, the walls' gap measured exactly (``lookup`` unused: the body models'
    signature)."""
    h = dt / cfg.substeps
    for _ in range(cfg.substeps):  # a few steps for all worlds at once
        # the exact gap to the walls (gdrl.sim.people.walls), the disc's radius off it
        gap, away = wall_gaps(grids, map_index, position, normal)
        gap = gap - radius
        velocity = orca_velocities(position, velocity, goal, speed, radius, bodies, (gap, away),
                                   cfg=cfg, step=h)  # fmt: skip
        # a move into a wall slides along it (its part towards the wall taken out), as RVO2's
        # agents slide along an obstacle's edge; a move refused both ways is not made
        inward = (velocity * away).sum(-1, keepdim=True).clamp(max=0)
        slide = velocity - inward * away
        ahead, aside = position + h * velocity, position + h * slide
        ok = _free(position, ahead, aside, radius, map_index, bodies, grids)
        ok_slide = _free(position, aside, ahead, radius, map_index, bodies, grids)
        velocity = torch.where(ok.unsqueeze(-1), velocity,
                               torch.where(ok_slide.unsqueeze(-1), slide, 0.0))  # fmt: skip
        position = position + h * velocity
    return position, velocity


def _free(old, new, other, radius, map_index, bodies, grids) -> Tensor:
    """``(B, N)``: whether a move from ``old`` to ``new`` keeps a disc out of the walls (their
    exact gap, :func:`~gdrl.sim.people.walls.wall_gaps`) and deepens no overlap (:func:`~gdrl.sim.people.walk.deepens_overlap`) with the
    others wherever they end: where they stood, ``new`` or their ``other`` move."""
    clear = wall_gaps(grids, map_index, new)[0] >= radius
    return clear & ~deepens_overlap(old, new, radius, bodies, (other,))
