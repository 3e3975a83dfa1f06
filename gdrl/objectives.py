"""Losses beside TorchRL's ``DQNLoss``.

:func:`large_margin_loss` is DQfD's supervised loss (Hester et al. 2018, eq. 2). TorchRL has
no demonstration loss for Q-learning (its discrete offline loss, ``DiscreteCQLLoss``, pushes
every action's value down rather than the expert's above the rest), so it is written here.
"""

from __future__ import annotations

import torch

__all__ = ["large_margin_loss"]


def large_margin_loss(
    q_values: torch.Tensor, expert_action: torch.Tensor, margin: float = 0.8
) -> torch.Tensor:
    """``mean[max_a (Q(s, a) + margin [a != a_E]) - Q(s, a_E)]``, zero once the expert's action
    leads every other by ``margin``.

    ``q_values``: ``(N, A)``; ``expert_action``: ``(N,)`` indices or ``(N, A)`` one-hot.
    """
    if q_values.ndim != 2:
        raise ValueError(f"q_values must be (N, A), got shape {tuple(q_values.shape)}")
    if expert_action.shape == q_values.shape:
        expert_action = expert_action.argmax(-1)
    expert_action = expert_action.reshape(-1).long()
    if expert_action.shape[0] != q_values.shape[0]:
        raise ValueError(
            f"expert_action has {expert_action.shape[0]} rows, q_values {q_values.shape[0]}"
        )
    if not margin >= 0:
        raise ValueError(f"margin must be >= 0, got {margin}")
    expert_q = q_values.gather(-1, expert_action.unsqueeze(-1)).squeeze(-1)
    penalty = torch.full_like(q_values, margin).scatter(-1, expert_action.unsqueeze(-1), 0.0)
    return ((q_values + penalty).amax(-1) - expert_q).mean()
