"""The way round the guide pair: the direction a person chooses to walk, as in Moussaïd, Helbing and
Theraulaz's cognitive heuristic, with the pair's bodies as what is in the way.

M. Moussaïd, D. Helbing and G. Theraulaz, "How simple rules determine pedestrian behavior and
crowd disasters", PNAS 108, 6884 (2011): a person looks over the directions ``alpha`` within
``field_of_view`` of the goal's ``alpha0``, sees for each how far ``f(alpha)`` they could walk
before meeting something (no farther than the horizon ``d_max``), and takes the one that brings
them nearest the goal's direction, minimising ``d_max^2 + f^2 - 2 d_max f cos(alpha0 - alpha)``;
they walk it at ``min(v0, f / tau)``, slowing where the way is short.

ORCA (:mod:`gdrl.sim.people.orca`) keeps bodies apart, but a body made of several discs (the
robot's rectangle, the cane, the follower) is not one velocity obstacle: each disc's half-plane
turns a person to its own side, and between them a person aimed at the pair stops. RVO2 draws
such bodies as polygons and leaves the route round them to a roadmap; gdrl lets each person
choose the way round by this heuristic, which sees the pair's bodies (moving, as they move) at a
margin, and ORCA then avoids everyone from there.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

__all__ = ["turns", "way_round"]


def turns(cfg, device=None) -> Tensor:
    """``(D,)`` [rad]: the ``cfg.directions`` turns from the goal's direction a person looks at,
    over ``cfg.field_of_view``, nearest the goal's first and of two as near the right one (the
    negative turn) first; one direction is the goal's own."""
    if cfg.directions == 1:
        return torch.zeros(1, device=device)
    half = math.radians(cfg.field_of_view / 2)
    turn = torch.linspace(-half, half, cfg.directions, device=device)
    return turn[turn.abs().argsort(stable=True)]


def way_round(
    position: Tensor, goal: Tensor, speed: Tensor, radius: Tensor, discs, cfg, velocity=None
) -> Tensor:  # fmt: skip
    """The preferred velocity ``(B, N, 2)`` of people at ``position`` walking to ``goal``
    ``(B, N, 2)`` at ``speed`` ``(B, N)`` with body ``radius`` ``(B, N)``, round the pair's
    ``discs`` (centres ``(B, P, 2)``, radii ``(P,)``, velocities ``(B, P, 2)``; or None) kept at
    ``cfg.body_margin`` (``cfg`` an :class:`~gdrl.sim.people.orca.ORCAConfig`) and, given their
    ``velocity`` ``(B, N, 2)``, round each other, as the heuristic's people do (no margin).
    Where the best way at the margin leaves a person less room than their own radius (beside
    a pair standing in a narrow corridor), they take the best way at touching: people squeeze
    past."""
    to_goal = goal - position
    distance = to_goal.norm(dim=-1)
    alpha0 = torch.atan2(to_goal[..., 1], to_goal[..., 0])  # (B, N)
    # nearest the goal's direction first, so that of equally good ways the straightest is taken,
    # and of two as straight the one to the right (-turn): people meeting head-on pass so
    turn = turns(cfg, position.device)  # (D,)
    alpha = alpha0.unsqueeze(-1) + turn  # (B, N, D)
    heading = torch.stack((torch.cos(alpha), torch.sin(alpha)), dim=-1)  # (B, N, D, 2)
    walk = speed[..., None, None] * heading
    others = torch.full_like(alpha, math.inf)
    if velocity is not None:  # the others as they walk now, not oneself
        reach = radius.unsqueeze(-1) + radius.unsqueeze(-2)  # (B, N, N)
        itself = torch.eye(radius.shape[-1], dtype=torch.bool, device=position.device)
        others = _meeting(
            position, walk, position.unsqueeze(1), velocity.unsqueeze(1), reach, itself
        )
    horizon = torch.minimum(distance, torch.full_like(distance, cfg.horizon_distance))
    if discs is None:
        return _best_way(heading, others, speed, horizon, turn, cfg)[0]
    centres, radii, velocities = discs
    ways = []
    for margin in (cfg.body_margin, 0.0):  # at the margin, and squeezing past at touching
        reach = radius[..., None] + radii + margin  # (B, N, P)
        tau = _meeting(position, walk, centres.unsqueeze(1), velocities.unsqueeze(1), reach)
        ways.append(_best_way(heading, tau.minimum(others), speed, horizon, turn, cfg))
    (kept, room), (squeezed, _) = ways
    return torch.where((room < radius).unsqueeze(-1), squeezed, kept)


def _best_way(heading, tau, speed, horizon, turn, cfg) -> tuple[Tensor, Tensor]:
    """The heuristic's choice among the ``heading`` ``(B, N, D, 2)`` met after ``tau``
    ``(B, N, D)``: the preferred velocity ``(B, N, 2)`` and the room [m] along it ``(B, N)``."""
    free = (speed.unsqueeze(-1) * tau).minimum(horizon.unsqueeze(-1))  # f(alpha), (B, N, D)
    d_max = horizon.unsqueeze(-1)
    miss = d_max.square() + free.square() - 2 * d_max * free * torch.cos(turn)
    best = miss.argmin(dim=-1, keepdim=True)  # the first of equals: the straightest
    chosen = heading.gather(2, best.unsqueeze(-1).expand(-1, -1, 1, 2)).squeeze(2)
    room = free.gather(2, best).squeeze(2)
    pace = torch.minimum(speed, room / cfg.reaction_time)
    return chosen * pace.unsqueeze(-1), room


def _meeting(position, walk, centres, velocities, reach, ignore=None) -> Tensor:
    """``(B, N, D)``: how soon each person walking each way ``walk`` ``(B, N, D, 2)`` meets the
    first of the discs at ``centres`` moving at ``velocities`` ``(B, 1, M, 2)``, radii plus the
    person's ``reach`` ``(B, N, M)``; ``ignore`` ``(N, M)`` masks pairs out. A way that closes on
    a disc already within reach is met at once; the others are free of it.

    :func:`~gdrl.sim.people.powerlaw.time_to_collision`'s quadratic, its terms expanded so that
    the ``(B, N, D, M)`` products are two matrix products, not ``(B, N, D, M, 2)`` tensors (1.4x
    faster for 1024 worlds of 8 people and 31 ways, in cProfile's time)."""
    offset = position.unsqueeze(2) - centres  # (B, N, M, 2): x_i - x_j
    velocities = velocities.expand_as(offset)
    # relative = walk - v_j: a = |walk|^2 - 2 walk.v_j + |v_j|^2, b = walk.offset - v_j.offset
    walk_v = walk @ velocities.transpose(-1, -2)  # (B, N, D, M)
    walk_o = walk @ offset.transpose(-1, -2)
    a = walk.square().sum(-1, keepdim=True) - 2 * walk_v + velocities.square().sum(-1).unsqueeze(2)
    b = walk_o - (velocities * offset).sum(-1).unsqueeze(2)
    c = (offset.square().sum(-1) - reach.square()).unsqueeze(2)  # (B, N, 1, M)
    d = b.square() - a * c
    tau = (-b - d.clamp_min(0).sqrt()) / a.clamp_min(1e-12)
    tau = torch.where((d > 0) & (b < 0) & (c > 0) & (a > 1e-12), tau, math.inf)
    tau = torch.where((c < 0) & (b < 0), 0.0, tau)  # inside already and closing: met at once
    if ignore is not None:
        tau = tau.masked_fill(ignore.unsqueeze(-2), math.inf)
    return tau.amin(-1)
