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

import numpy as np
import torch
from tensordict import TensorDictBase

from gdrl.sim import kinematics
from gdrl.world.planning import GridPlanner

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
        self.cost_to_go = _cost_to_go_fields(env)

    @classmethod
    def for_env(cls, env, **kwargs) -> LookaheadPolicy:
        return cls(env, **kwargs)

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        env, seqs = self.env, self.sequences
        b, k = td.batch_size[0], seqs.shape[0]

        def tile(x):  # (B, ...) -> (B * K, ...)
            return x.repeat_interleave(k, dim=0)

        state = tile(torch.cat((td["robot_pose"], td["follower_pose"][:, 2:]), dim=-1))
        speed, turn_rate = tile(td["speed"][:, 0]), tile(td["turn_rate"][:, 0])
        # the speed reaches its level every step under the default limits: the level is the nearest
        level = (tile(td["speed"]) - env.target_speeds).abs().argmin(-1)
        episode = tile(td["episode_index"][:, 0])
        map_index = env.pool.map_index[episode]
        blocked = torch.zeros(b * k, dtype=torch.bool, device=env.device)
        for step in range(self.horizon):  # a few model steps for all worlds and sequences at once
            action = seqs[:, step].repeat(b)
            level, speed, turn_rate = env.commands(level, speed, turn_rate, action)
            state = kinematics.step(
                state,
                speed,
                turn_rate,
                env.dt,
                cane_length=env.robot.cane_length,
                hitch_offset=env.robot.hitch,
                substeps=env.config.substeps,
            )
            robot_hit, follower_hit = env.pair.collisions(env.pool.grids, map_index, state)
            jackknife = kinematics.hitch_angle(state).abs() > env.robot.max_hitch_angle
            blocked |= robot_hit | follower_hit | jackknife
        # the episode indexes the cost fields as a map index would the grids (same cells)
        to_go = env.pool.grids.lookup(self.cost_to_go, episode, state[:, None, :2], _UNREACHABLE)
        to_go = to_go[:, 0]
        cost = to_go + self.hitch_weight * kinematics.hitch_angle(state).abs()
        cost = torch.where(blocked, cost + _BLOCKED, cost).reshape(b, k)
        td.set("action", seqs[cost.argmin(dim=-1), 0])
        return td


_UNREACHABLE = 1e4  # [m] cost-to-go of a cell the global planner cannot reach
_BLOCKED = 1e6  # added to a sequence that collides or jackknifes: chosen only if all do


def _cost_to_go_fields(env) -> torch.Tensor:
    """``(E, H, W)``: per pool episode, the global planner's path cost [m] from every cell of
    its map to its goal (``_UNREACHABLE`` where there is no path)."""
    pool = env.pool
    grids = pool.grids
    occupied = grids.occupied.cpu().numpy()
    distance = grids.distance.cpu().numpy()
    planners = {}
    fields = []
    for episode in range(pool.num_episodes):  # one Dijkstra per episode, when the policy is built
        m = int(pool.map_index[episode])
        if m not in planners:
            planners[m] = GridPlanner(
                occupied[m],
                distance[m],
                resolution=grids.resolution,
                origin=grids.origin,
                lethal_radius=env.robot.width / 2,
            )
        planner = planners[m]
        goal = planner.cell_of(pool.goal[episode].cpu().numpy())
        planner.allow(goal)
        cost, _ = planner.distances_from(goal)
        fields.append(np.where(np.isfinite(cost), cost, _UNREACHABLE))
    return torch.as_tensor(np.stack(fields), dtype=torch.float32, device=env.device)
