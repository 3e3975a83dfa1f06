"""Where people start and head for in CrowdNav's open-space scenarios (``env.pedestrians.layout``),
laid round the middle of each world's route.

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

Each call draws ``C`` candidates per person; :class:`gdrl.envs.crowd.Crowd` takes the first one
clear of the pair, of the others and of the walls, as CrowdNav redraws a colliding human.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

__all__ = ["layout_candidates"]


def layout_candidates(
    layout: str, start: Tensor, goal: Tensor, count: int, candidates: int, cfg, rng
) -> tuple[Tensor, Tensor]:  # fmt: skip
    """Start and goal candidates ``(B, N, C, 2)`` [m] for ``count`` people in each world whose
    pair starts at ``start`` ``(B, 2)`` and heads for ``goal`` ``(B, 2)`` (``cfg`` a
    :class:`~gdrl.sim.crowd.PedestrianConfig`)."""
    b = start.shape[0]
    shape = (b, count, candidates)

    def uniform():
        return torch.rand(shape, generator=rng, device=start.device)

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
    middle = ((start + goal) / 2)[:, None, None]
    along = goal - start
    along = along / along.norm(dim=-1, keepdim=True).clamp_min(1e-9)  # the route's +y
    across = torch.stack((along[:, 1], -along[:, 0]), dim=-1)  # its +x, to the right

    def world(points):
        return (
            middle
            + points[..., :1] * across[:, None, None]
            + points[..., 1:] * along[:, None, None]
        )

    return world(local), world(target)
