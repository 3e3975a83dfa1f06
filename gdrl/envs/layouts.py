"""Where people start and head for in CrowdNav's open-space scenarios (``env.pedestrians.layout``),
laid round the middle of each world's route, and on a passage's walkways.

C. Chen, Y. Liu, S. Kreiss and A. Alahi, "Crowd-robot interaction: crowd-aware robot
navigation with attention-based deep reinforcement learning", ICRA 2019 (``crowd_sim.py``'s
``generate_circle_crossing_human`` and ``generate_square_crossing_human``). There the robot
walks from (0, -4) to (0, 4); here the frame is the pair's route: its middle is the origin and
its direction the +y axis, so a route 8 m long is CrowdNav's.

* ``circle``: a person starts at angle ``theta`` on the circle of ``circle_radius`` round the
  middle, moved by up to half a metre along each axis (CrowdNav's noise of ``v_pref / 2`` at
  1 m/s), and walks to the point opposite.
* ``square``: a person starts on one side of the route, up to ``square_width / 2`` from it and
  anywhere within ``square_width / 2`` along it, and walks to a point drawn the same way on the
  other side.

* ``walkway``: a person starts anywhere along one of the map's walkways (a passage's,
  :mod:`gdrl.world.passages`: through a junction, out of a door), drawn at random, and walks
  to one of its ends, drawn at random, then to the other.

CrowdNav's people stop at their goals, its robot walking as fast as they do; the pair walks at
a third of their speed, and would meet them standing, so here people walk back to where they
started, and across again, as long as the episode lasts.

Each call draws ``C`` candidates per person; :class:`gdrl.envs.crowd.Crowd` takes the first one
whose start is clear of the pair and whose goal of the pair's goal, both in free space and apart
from the others' (CrowdNav redraws a human that collides), else a free point as ``free`` does.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

__all__ = ["layout_candidates", "map_walkways"]


def layout_candidates(
    layout: str, start: Tensor, goal: Tensor, count: int, candidates: int, cfg, rng, bounds,
    ways: tuple[Tensor, Tensor] | None = None,
) -> tuple[Tensor, Tensor, Tensor]:  # fmt: skip
    """Start, goal and home candidates ``(B, N, C, 2)`` [m] for ``count`` people in each world
    whose pair starts at ``start`` ``(B, 2)`` and heads for ``goal`` ``(B, 2)`` (``cfg`` a
    :class:`~gdrl.sim.crowd.PedestrianConfig`), on a map spanning ``bounds`` = (lowest,
    highest) ``(x, y)`` [m]: the layout's middle moves in where it would leave the map. A
    person walks to its goal, then home, and again. ``ways``: each world's walkways ``(B, W,
    2, 2)`` and how many are real ``(B,)`` (:func:`map_walkways`), for ``walkway``."""
    b = start.shape[0]
    shape = (b, count, candidates)

    def uniform():
        return torch.rand(shape, generator=rng, device=start.device)

    if layout == "walkway":
        segments, number = ways
        pick = (uniform() * number.view(b, 1, 1)).long().clamp(max=segments.shape[1] - 1)
        ends = segments[torch.arange(b, device=start.device).view(b, 1, 1), pick]  # (B,N,C,2,2)
        coin = (uniform() < 0.5).long()[..., None, None].expand(-1, -1, -1, 1, 2)
        to, fro = ends.gather(3, coin)[..., 0, :], ends.gather(3, 1 - coin)[..., 0, :]
        return fro + uniform().unsqueeze(-1) * (to - fro), to, fro
    if layout == "circle":
        theta = 2 * math.pi * uniform()
        r = cfg.circle_radius
        local = torch.stack((r * torch.cos(theta) + uniform() - 0.5,
                             r * torch.sin(theta) + uniform() - 0.5), dim=-1)  # fmt: skip
        target = -local
    elif layout == "square":
        side = torch.where(uniform() < 0.5, 1.0, -1.0)
        half = cfg.square_width / 2
        local = torch.stack((side * uniform() * half, (uniform() - 0.5) * 2 * half), dim=-1)
        target = torch.stack((-side * uniform() * half, (uniform() - 0.5) * 2 * half), dim=-1)
    else:
        raise ValueError(f"env.pedestrians.layout: no candidates for {layout!r}")
    middle = _inside((start + goal) / 2, layout, cfg, bounds)[:, None, None]
    along = goal - start
    along = along / along.norm(dim=-1, keepdim=True).clamp_min(1e-9)  # the route's +y
    across = torch.stack((along[:, 1], -along[:, 0]), dim=-1)  # its +x, to the right

    def world(points):
        return (
            middle
            + points[..., :1] * across[:, None, None]
            + points[..., 1:] * along[:, None, None]
        )

    home = world(local)
    return home, world(target), home


def map_walkways(pool, device) -> tuple[Tensor, Tensor]:
    """Per map, the walkways of its first episode ``(K, W, 2, 2)`` [m] and how many are real
    ``(K,)``, for ``layout=walkway``; a map with none is an error naming the scenarios that
    have them."""
    maps = pool.grids.distance.shape[0]
    number = pool.num_walkways
    if number is None or (number == 0).any():
        raise ValueError(
            "env.pedestrians.layout=walkway: a map of this scenario has no walkways; "
            "env.scenario=junction and doorway have them"
        )
    first = [int((pool.map_index == k).nonzero()[0, 0]) for k in range(maps)]  # once, at build
    episodes = torch.tensor(first, device=pool.start.device)
    return pool.walkways[episodes].to(device), number[episodes].to(device)


def _inside(middle: Tensor, layout: str, cfg, bounds) -> Tensor:
    """``middle`` ``(B, 2)`` moved in so that the layout, turned any way, fits the map's
    ``bounds`` with a person's width to spare (the map's middle where it cannot)."""
    if layout == "circle":
        reach = cfg.circle_radius + 0.5 * math.sqrt(2)
    else:
        reach = cfg.square_width / 2 * math.sqrt(2)
    reach += cfg.radius[1]
    low, high = (torch.as_tensor(b, dtype=middle.dtype, device=middle.device) for b in bounds)
    lo, hi = low + reach, high - reach
    centre = (low + high) / 2
    return torch.where(lo <= hi, middle.clamp(min=lo, max=hi), centre)
