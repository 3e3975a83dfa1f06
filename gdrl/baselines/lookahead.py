"""A receding-horizon planner on the tractor-trailer model: it knows the map and the follower.

Each step, for every world at once, it rolls out a set of action sequences (two motion
primitives: one action held for the first half of the horizon, one for the second; 25 sequences
with the 5 ``meta`` actions) with the env's own dynamics (:meth:`GuideDogEnv.commands`, the RK4
kinematics, the collision points of robot, follower and cane, the hitch-angle limit). It rejects
the sequences in which anything collides or jackknifes, scores the rest by the cost-to-go from
where they end (the global planner's path cost to the goal on the map, which grows near
obstacles) plus a hitch-angle term, and executes the first action of the best one.

What it knows that a learned agent does not: the whole map, the goal, and the exact model of
robot and follower (no sensor noise). What it costs: ``H x K`` model steps per world per
decision, all worlds and sequences in one batch, and one Dijkstra per pool episode when built.
"""

from __future__ import annotations

import itertools

import torch
from tensordict import TensorDictBase
from torch import Tensor

from gdrl.baselines.fields import UNREACHABLE, goal_distance_fields
from gdrl.baselines.model import model_state, model_step, unsafe
from gdrl.sim import kinematics

__all__ = ["LookaheadPolicy"]


class LookaheadPolicy:
    """Receding-horizon search over two-primitive action sequences (module docstring).

    Args:
        env: the :class:`~gdrl.envs.guide_dog.GuideDogEnv` it plans for (its pool, pair, actions).
        horizon: [steps] of each rolled-out sequence.
        hitch_weight: [m/rad] cost of the final hitch angle, beside the cost-to-go [m].
    """

    knows = "the map, the goal and the exact robot-cane-follower model"

    def __init__(self, env, *, horizon: int = 4, hitch_weight: float = 0.5) -> None:
        if horizon < 2:
            raise ValueError(f"policy.horizon must be >= 2 steps, got {horizon}")
        self.env, self.horizon, self.hitch_weight = env, horizon, hitch_weight
        n = env.action_set.n
        pairs = torch.tensor(list(itertools.product(range(n), repeat=2)), device=env.device)
        half = horizon // 2
        # (K, H): action a for the first half, b for the rest
        self.sequences = torch.cat(
            (pairs[:, :1].expand(-1, half), pairs[:, 1:].expand(-1, horizon - half)), dim=1
        )
        self.cost_to_go = goal_distance_fields(env)

    @classmethod
    def for_env(cls, env, **kwargs) -> LookaheadPolicy:
        return cls(env, **kwargs)

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        env, seqs = self.env, self.sequences
        b, k = td.batch_size[0], seqs.shape[0]

        def tile(x):  # (B, ...) -> (B * K, ...)
            return x.repeat_interleave(k, dim=0)

        current = model_state(td, env)
        current = current.unsqueeze(1).expand(b, k).reshape(-1).clone()  # (B * K,) rollouts
        episode = tile(td["episode_index"][:, 0])
        blocked = torch.zeros(b * k, dtype=torch.bool, device=env.device)
        extra = torch.zeros(b * k, device=env.device)
        for step in range(self.horizon):  # a few model steps for all worlds and sequences at once
            action = seqs[:, step].repeat(b)
            current, contact, _ = model_step(env, current, action, episode, margins=False)
            blocked |= unsafe(contact)
            extra = extra + self.step_cost(step, current["state"], td, k)
        state = current["state"]
        # the episode indexes the cost fields as a map index would the grids (same cells)
        to_go = env.pool.grids.lookup(self.cost_to_go, episode, state[:, None, :2], UNREACHABLE)
        to_go = to_go[:, 0]
        cost = to_go + self.hitch_weight * kinematics.hitch_angle(state).abs() + extra
        cost = torch.where(blocked, cost + _BLOCKED, cost).reshape(b, k)
        td.set("action", seqs[cost.argmin(dim=-1), 0])
        return td

    def step_cost(self, step: int, state: Tensor, td: TensorDictBase, k: int) -> Tensor | float:
        """A cost added to each rollout ``(B * K,)`` after model step ``step`` (from 0), its
        pair states ``state`` ``(B * K, 4)``, the ``K`` rollouts of each world of ``td`` side by
        side: none here; a subclass prices what the map does not hold (people, say)."""
        return 0.0


_BLOCKED = 1e6  # added to a sequence that collides or jackknifes: chosen only if all do
