"""The routes people walk with ``env.pedestrians.routes=path``: per map, its first episode's
start, local targets and goal (a corridor's centre line), and the point of a route a person
heads for, to the right of it by ``keep_right``."""

from __future__ import annotations

import torch
from torch import Tensor

from gdrl.world.scenarios import ScenarioPool

__all__ = ["map_routes", "route_point"]


def route_point(route, length, leg, direction, offset: float) -> Tensor:
    """``(B, N, 2)``: route point ``leg`` ``(B, N)`` of each world's ``route`` ``(B, T, 2)``
    (``length`` ``(B,)`` real points), ``offset`` [m] to the right of a person walking it in
    ``direction`` (+1 or -1): along the leg that ends there, or at a route's end the one after."""

    def point(index):
        index = index.clamp(min=0).minimum((length - 1).view(-1, 1))
        return route.gather(1, index.unsqueeze(-1).expand(-1, -1, 2))

    here = point(leg)
    if offset == 0:
        return here
    into, out = here - point(leg - direction), point(leg + direction) - here
    heading = torch.where(into.norm(dim=-1, keepdim=True) > 1e-6, into, out)
    heading = heading / heading.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    return here + offset * torch.stack((heading[..., 1], -heading[..., 0]), dim=-1)


def map_routes(pool: ScenarioPool, device) -> tuple[Tensor, Tensor]:
    """Per map, the route of its first episode: the start, the local targets and the goal,
    ``(K, T + 1, 2)`` padded with the goal, and the count of real points ``(K,)``."""
    maps = pool.grids.distance.shape[0]
    first = [int((pool.map_index == k).nonzero()[0, 0]) for k in range(maps)]  # once, at build
    episodes = torch.tensor(first, device=pool.start.device)
    points = torch.cat((pool.start[episodes, None, :2], pool.targets[episodes]), dim=1)
    return points.to(device), (pool.num_targets[episodes] + 1).to(device)
