"""The integration every body-aware crowd model shares: explicit Euler substeps, the speed cap,
and moves refused that would put a disc into a wall or deepen an overlap with a body."""

from __future__ import annotations

import torch
from torch import Tensor

from gdrl.sim.people.bodies import PairBodies, nearest

__all__ = ["deepens_overlap", "euler_walk"]


def euler_walk(position, velocity, speed, radius, map_index, bodies, dt, *, cfg, grids, lookup,
               accelerate):  # fmt: skip
    """``cfg.substeps`` explicit Euler steps (``cfg`` a :class:`~gdrl.sim.crowd.PedestrianConfig`)
    of the accelerations ``accelerate(position, velocity)`` ``(B, N, 2)``; ``lookup(field,
    map_index, points)`` reads the maps. Speeds are capped at ``max_speed_factor`` times the
    preferred ``speed``; a move that would put a disc into an obstacle's clearance or deepen an
    overlap (:func:`deepens_overlap`) is not made, and that person stops. Returns the new
    ``(position, velocity)``."""
    h = dt / cfg.substeps
    cap = (cfg.max_speed_factor * speed).unsqueeze(-1)
    for _ in range(cfg.substeps):  # a few integration steps for all worlds at once
        velocity = velocity + h * accelerate(position, velocity)
        velocity = velocity * (cap / velocity.norm(dim=-1, keepdim=True).clamp_min(1e-6)).clamp(
            max=1.0
        )
        moved = position + h * velocity
        # the clearance bounds every point of a cell, so a disc within it is in free space
        blocked = lookup(grids.clearance, map_index, moved) < radius
        blocked = blocked | deepens_overlap(position, moved, radius, bodies)
        position = torch.where(blocked.unsqueeze(-1), position, moved)
        velocity = torch.where(blocked.unsqueeze(-1), 0.0, velocity)
    return position, velocity


def deepens_overlap(
    old: Tensor, new: Tensor, radius: Tensor, bodies: PairBodies | None, others=()
) -> Tensor:  # fmt: skip
    """``(B, N)``: whether moving from ``old`` to ``new`` ``(B, N, 2)`` would put a person's disc
    into another's (at the other's old or new position, or any of ``others`` ``(B, N, 2)``) or
    into a body of the pair, deeper than it is now. Moves so checked keep apart whatever the
    others do: each is clear of where they stood and of every place they may go."""
    reach = radius.unsqueeze(2) + radius.unsqueeze(1)
    now = (old.unsqueeze(2) - old.unsqueeze(1)).norm(dim=-1) - reach
    n = old.shape[1]
    itself = torch.eye(n, dtype=torch.bool, device=old.device)
    deeper = torch.zeros_like(radius, dtype=torch.bool)
    for there in (old, new, *others):
        gap = (new.unsqueeze(2) - there.unsqueeze(1)).norm(dim=-1) - reach
        deeper = deeper | ((gap < 0) & (gap < now) & ~itself).any(dim=-1)
    if bodies is not None:
        before, after = nearest(bodies, old, radius)[0], nearest(bodies, new, radius)[0]
        deeper = deeper | ((after < 0) & (after < before)).any(dim=-1)
    return deeper
