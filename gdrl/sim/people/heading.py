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

from gdrl.sim.people.powerlaw import time_to_collision

__all__ = ["way_round"]


def way_round(
    position: Tensor, goal: Tensor, speed: Tensor, radius: Tensor, discs, cfg
) -> Tensor:  # fmt: skip
    """The preferred velocity ``(B, N, 2)`` of people at ``position`` walking to ``goal``
    ``(B, N, 2)`` at ``speed`` ``(B, N)`` with body ``radius`` ``(B, N)``, round the pair's
    ``discs`` (centres ``(B, P, 2)``, radii ``(P,)``, velocities ``(B, P, 2)``) kept at
    ``cfg.body_margin`` (``cfg`` an :class:`~gdrl.sim.people.orca.ORCAConfig`)."""
    centres, radii, velocities = discs
    to_goal = goal - position
    distance = to_goal.norm(dim=-1)
    alpha0 = torch.atan2(to_goal[..., 1], to_goal[..., 0])  # (B, N)
    half = math.radians(cfg.field_of_view / 2)
    turn = torch.linspace(-half, half, cfg.directions, device=position.device)  # (D,)
    # nearest the goal's direction first, so that of equally good ways the straightest is taken
    turn = turn[turn.abs().argsort(stable=True)]
    alpha = alpha0.unsqueeze(-1) + turn  # (B, N, D)
    heading = torch.stack((torch.cos(alpha), torch.sin(alpha)), dim=-1)  # (B, N, D, 2)
    walk = speed[..., None, None] * heading
    # walking each way at the preferred speed, how soon each disc is met (x_i - x_j, v_i - v_j)
    offset = (position.unsqueeze(2) - centres.unsqueeze(1)).unsqueeze(2)  # (B, N, 1, P, 2)
    relative = walk.unsqueeze(3) - velocities[:, None, None]  # (B, N, D, P, 2)
    reach = radius[..., None, None] + radii + cfg.body_margin  # (B, N, 1, P)
    tau = time_to_collision(offset, relative, reach)[0].amin(-1)  # (B, N, D)
    # inside a margin already: ways that close on a disc are met at once, the others are free
    closing = ((offset.square().sum(-1) < reach.square()) & ((offset * relative).sum(-1) < 0)).any(-1)
    tau = torch.where(closing, 0.0, tau)
    horizon = torch.minimum(distance, torch.full_like(distance, cfg.horizon_distance))
    free = (speed.unsqueeze(-1) * tau).minimum(horizon.unsqueeze(-1))  # f(alpha), (B, N, D)
    d_max = horizon.unsqueeze(-1)
    miss = d_max.square() + free.square() - 2 * d_max * free * torch.cos(turn)
    best = miss.argmin(dim=-1, keepdim=True)  # the first of equals: the straightest
    chosen = heading.gather(2, best.unsqueeze(-1).expand(-1, -1, 1, 2)).squeeze(2)
    room = free.gather(2, best).squeeze(2)
    pace = torch.minimum(speed, room / cfg.reaction_time)
    return chosen * pace.unsqueeze(-1)
