"""Where new pedestrians may stand: clear of the guide pair, and apart from one another, each
placed in turn at the first of its candidate points that fits."""

from __future__ import annotations

import torch
from torch import Tensor

__all__ = ["APART", "CLEAR_OF_PAIR", "clear_of", "first_fit"]

CLEAR_OF_PAIR = 1.0  # [m] pedestrians start at least this far from the robot and follower
APART = 0.1  # [m] between two pedestrians' discs at the start


def clear_of(candidates: Tensor, away_from, radius: Tensor) -> Tensor:
    """``(B', N, C)``: which ``candidates`` ``(B', N, C, 2)`` lie ``CLEAR_OF_PAIR`` plus the
    person's ``radius`` ``(B', N)`` from the discs ``away_from`` (centres ``(B', M, 2)``, radii
    ``(M,)``)."""
    b, n, c, _ = candidates.shape
    centres, radii = away_from
    gap = (torch.cdist(candidates.flatten(1, 2), centres) - radii).amin(-1).view(b, n, c)
    return gap >= CLEAR_OF_PAIR + radius.unsqueeze(-1)


def first_fit(candidates: Tensor, ok: Tensor, radius: Tensor, paired: Tensor | None = None):
    """People in turn, each at the first of its ``candidates`` ``(B', N, C, 2)`` that is ``ok``
    ``(B', N, C)`` and ``APART`` from those placed before, as is its ``paired`` candidate (a
    goal) from theirs: the points ``(B', N, 2)``, the candidates' indices and whether one was
    found ``(B', N)`` (else the first candidate)."""
    b, n = candidates.shape[:2]
    chosen = candidates[:, :, 0].clone()
    partner = None if paired is None else paired[:, :, 0].clone()
    index = torch.zeros(b, n, dtype=torch.long, device=candidates.device)
    found = torch.zeros(b, n, dtype=torch.bool, device=candidates.device)
    for i in range(n):  # N is small
        fits = ok[:, i] & _apart(candidates[:, i], chosen[:, :i], radius, i)
        if paired is not None:
            fits = fits & _apart(paired[:, i], partner[:, :i], radius, i)
        first = fits.float().argmax(-1)  # (B',), 0 if none is
        found[:, i] = fits.any(-1)
        pick = first.view(b, 1, 1).expand(b, 1, 2)
        chosen[:, i] = candidates[:, i].gather(1, pick)[:, 0]
        if paired is not None:
            partner[:, i] = paired[:, i].gather(1, pick)[:, 0]
        index[:, i] = first
    return chosen, index, found


def _apart(points: Tensor, placed: Tensor, radius: Tensor, i: int) -> Tensor:
    """``(B', C)``: which of person ``i``'s ``points`` ``(B', C, 2)`` lie ``APART`` from the
    discs ``placed`` ``(B', i, 2)`` of the people before it (radii from ``radius``)."""
    gap = (points.unsqueeze(2) - placed.unsqueeze(1)).norm(dim=-1)
    return (gap - radius[:, i, None, None] - radius[:, None, :i] >= APART).all(-1)
