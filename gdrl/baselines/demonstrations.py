"""Expert demonstrations: transitions driven by a baseline, in the collector's format.

A baseline that knows the map (the :class:`~gdrl.baselines.LatticePolicy`) drives a batch of
worlds of the training env's own scenario pool; what it did is a batch of transitions with the
same keys a TorchRL ``Collector`` gives, ready for a replay buffer and a demonstration loss
(:func:`gdrl.objectives.large_margin_loss`, as in DQfD, Hester et al. 2018).
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase

__all__ = ["collect_demonstrations"]


def collect_demonstrations(
    env: EnvBase, expert, frames: int, *, postproc=None, planned_only: bool = True
) -> TensorDictBase:
    """At least ``frames`` transitions of ``expert`` driving every world of ``env``, flat.

    The worlds run ``ceil(frames / B)`` steps; each world's finished episodes reset to the next
    pool episode (``break_when_any_done=False``). ``postproc``: a collector post-processor, such
    as TorchRL's ``MultiStep`` for n-step targets, applied to the ``(B, T)`` rollout as a
    collector would. ``planned_only``: drop the transitions in which the expert says (its
    ``planned`` key) it acted without a plan, so that only its planned driving is imitated.
    """
    if frames < 1:
        raise ValueError(f"demonstrations: frames must be >= 1, got {frames}")
    worlds = env.batch_size[0]
    steps = -(-frames // worlds)
    with torch.no_grad():
        rollout = env.rollout(steps, expert, break_when_any_done=False)
    if postproc is not None:
        rollout = postproc(rollout)
    flat = rollout.reshape(-1)
    if planned_only and "planned" in flat.keys():
        flat = flat[flat["planned"][:, 0]]
    return flat
