"""A hybrid-A* planner over the env's motion primitives, in the pair's state.

The search runs on the pair's continuous state (robot pose, cane heading, speed, turn rate,
speed level, local target) and prunes on a discretised key: the robot's cell (``cell`` metres),
its heading (``heading_bins``), the hitch angle (``hitch_bins`` over the jackknife limit) and the
speed level; the first node to reach a key claims it (hybrid A*). A motion primitive is one env
action held for ``steps_per_primitive`` decision steps, rolled out with the env's own dynamics
(:func:`gdrl.baselines.model.model_step`), so every plan is one the env executes exactly.

* A primitive in which the robot, the follower or the cane touches an obstacle, or the hitch
  angle passes the jackknife limit, is rejected (:func:`gdrl.baselines.model.unsafe`).
* The cost is time [s] plus ``margin_weight`` per second a body (the cane counting with the
  follower) spends within the safety margin;
  the heuristic is the geodesic distance from the robot to the goal over the top speed, weighted
  by ``heuristic_weight`` (weighted A*: at most that factor from the cheapest plan).
* The goal test is the env's: the last local target reached, the targets passed in order.

A world gets ``found`` (a plan to the goal), or no plan: ``exhausted`` (every reachable key was
expanded; there is no plan within the discretisation) or over its ``max_expansions`` budget.

All worlds search in lockstep: each iteration pops the ``pops`` best open nodes of every world
and expands them with every action in one batched rollout. The open and closed sets are tensors
(a dense table of claimed keys, worlds taken in chunks that fit ``table_budget``); the only host
syncs are the loop's end test and the plan lengths.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import torch
from tensordict import TensorDict
from torch import Tensor

from gdrl.baselines.fields import UNREACHABLE, goal_distance_fields
from gdrl.baselines.model import model_step, unsafe
from gdrl.sim import kinematics

__all__ = ["LatticePlanner", "Plan"]


@dataclass
class Plan:
    """Plans for ``B`` worlds: ``actions`` ``(B, T)`` (-1 past a plan's end), the states the env
    will pass through, ``states`` ``(B, T + 1, 4)``, and per world ``length`` (steps), ``found``,
    ``exhausted`` and ``expansions``; ``seconds`` of planning for all of them."""

    actions: Tensor
    states: Tensor
    length: Tensor
    found: Tensor
    exhausted: Tensor
    expansions: Tensor
    seconds: float


class LatticePlanner:
    """Hybrid A* for the env ``env`` (module docstring).

    Args:
        env: the :class:`~gdrl.envs.guide_dog.GuideDogEnv` it plans in (map, pool, model).
        steps_per_primitive: [steps] an action is held this long.
        cell: [m] key cell of the robot's position.
        heading_bins, hitch_bins: key bins of the robot's heading and of the hitch angle.
        heuristic_weight: weighted-A* factor on the heuristic (1: optimal within the key).
        margin_weight: [s/s] cost per second of each body within the safety margin.
        pops: nodes each world expands per iteration.
        max_expansions: per world and plan.
        table_budget: [entries] of the claimed-key table, worlds x keys, per chunk of worlds.
    """

    def __init__(
        self,
        env,
        *,
        steps_per_primitive: int = 2,
        cell: float = 0.2,
        heading_bins: int = 16,
        hitch_bins: int = 7,
        heuristic_weight: float = 1.5,
        margin_weight: float = 0.5,
        pops: int = 32,
        max_expansions: int = 20000,
        table_budget: int = 2**28,
    ) -> None:
        checks = {
            "steps_per_primitive": steps_per_primitive >= 1,
            "cell": cell > 0,
            "heading_bins": heading_bins >= 1,
            "hitch_bins": hitch_bins >= 1,
            "heuristic_weight": heuristic_weight >= 1,
            "margin_weight": margin_weight >= 0,
            "pops": pops >= 1,
            "max_expansions": max_expansions >= 1,
        }
        bad = [name for name, ok in checks.items() if not ok]
        if bad:
            raise ValueError(f"policy: invalid {bad} (counts >= 1, cell > 0, weight >= 1)")
        self.env = env
        self.m, self.cell = steps_per_primitive, cell
        self.heading_bins, self.hitch_bins = heading_bins, hitch_bins
        self.weight, self.margin_weight = heuristic_weight, margin_weight
        self.pops, self.max_expansions = pops, max_expansions
        x0, x1, y0, y1 = env.pool.grids.extent
        self.key_cols = math.ceil((x1 - x0) / cell)
        self.key_rows = math.ceil((y1 - y0) / cell)
        levels = len(env.target_speeds)
        self.num_keys = self.key_rows * self.key_cols * heading_bins * hitch_bins * levels
        self.chunk = max(1, table_budget // self.num_keys)
        self.goal_distance = goal_distance_fields(env, inflation_cost=0.0)
        # [m] per episode and local target: the chain of straight lines from it to the goal
        gaps = (env.pool.targets[:, 1:] - env.pool.targets[:, :-1]).norm(dim=-1)
        self.remaining = torch.nn.functional.pad(gaps.flip(1).cumsum(1).flip(1), (0, 1))

    # ----------------------------------------------------------------------------- interface
    def plan(self, start: TensorDict, episode: Tensor) -> Plan:
        """Plans from the model states ``start`` (:func:`~gdrl.baselines.model.model_state`,
        ``(B,)``) to the goals of pool episodes ``episode`` ``(B,)``."""
        began = time.perf_counter()
        parts = [
            self._search(start[i : i + self.chunk], episode[i : i + self.chunk])
            for i in range(0, start.batch_size[0], self.chunk)  # chunks of worlds, not worlds
        ]
        found, exhausted, expansions = (torch.cat(p) for p in list(zip(*parts, strict=True))[:3])
        depth = max(p[3].shape[1] for p in parts)
        primitives = torch.cat([_pad(p[3], depth) for p in parts])
        actions, states, length = self._unroll(start, episode, primitives, found)
        seconds = time.perf_counter() - began
        return Plan(actions, states, length, found, exhausted, expansions, seconds)

    def plan_episodes(self, episodes: Tensor | None = None) -> Plan:
        """Plans pool episodes (default: all) from their start, as the env resets them: the
        feasibility oracle of a scenario pool (``found``: the pair can reach the goal unhurt
        with the env's actions; ``exhausted``: it cannot, within the discretisation)."""
        env, pool = self.env, self.env.pool
        if episodes is None:
            episodes = torch.arange(pool.num_episodes, device=env.device)
        level = env.action_config.initial_speed_level
        zeros = torch.zeros(episodes.shape[0], device=env.device)
        start = TensorDict(
            {
                "state": env.pair.straight_state(pool.start[episodes]),
                "speed": zeros + env.target_speeds[level],
                "turn_rate": zeros,
                "level": zeros.long() + level,
                "target": zeros.long(),
            },
            batch_size=episodes.shape,
        )
        return self.plan(start, episodes)

    # -------------------------------------------------------------------------------- search
    def _key(self, node: TensorDict) -> Tensor:
        """The discretised key of model states ``(...)``, long in ``[0, num_keys)``."""
        state = node["state"]
        ox, oy = self.env.pool.grids.origin
        col = ((state[..., 0] - ox) / self.cell).floor().long().clamp(0, self.key_cols - 1)
        row = ((state[..., 1] - oy) / self.cell).floor().long().clamp(0, self.key_rows - 1)
        heading = (state[..., 2] + math.pi) / (2 * math.pi) * self.heading_bins
        heading = heading.floor().long() % self.heading_bins
        limit = self.env.robot.max_hitch_angle
        hitch = (kinematics.hitch_angle(state) + limit) / (2 * limit) * self.hitch_bins
        hitch = hitch.floor().long().clamp(0, self.hitch_bins - 1)
        levels = len(self.env.target_speeds)
        cell = row * self.key_cols + col
        return ((cell * self.heading_bins + heading) * self.hitch_bins + hitch) * levels + node[
            "level"
        ]

    def _heuristic(self, node: TensorDict, episode: Tensor) -> Tensor:
        """[s] how far the robot still has to go, at the top speed: the larger of the geodesic
        distance to the goal and the distance to the current local target plus the chain of
        targets after it (the env credits the goal only with the targets taken in order), each
        less the reach radius."""
        pool, radius = self.env.pool, self.env.target_radius
        xy = node["state"][..., :2].reshape(-1, 2)
        episode, target = episode.reshape(-1), node["target"].reshape(-1)
        geodesic = pool.grids.lookup(self.goal_distance, episode, xy[:, None], UNREACHABLE)[:, 0]
        to_target = (pool.targets[episode, target] - xy).norm(dim=-1)
        along = to_target + self.remaining[episode, target]
        distance = torch.maximum(geodesic, along) - radius
        return (distance.clamp(min=0) / float(self.env.max_speed)).reshape(node.batch_size)

    def _search(self, start: TensorDict, episode: Tensor):
        """Lockstep weighted A* for the worlds of one chunk: ``(found, exhausted, expansions,
        primitives)``, the last ``(B, D)`` the actions of the found plans' primitives (-1 pad)."""
        t = _Tables.empty(start, self.max_expansions * self.env.n_actions + 1, self.num_keys)
        b, dev = start.batch_size[0], start.device
        rows = torch.arange(b, device=dev)
        t.f[:, 0] = self.weight * self._heuristic(start, episode)
        t.claimed[rows, self._key(start)] = True
        found = torch.full((b,), -1, dtype=torch.long, device=dev)
        expansions = torch.zeros(b, dtype=torch.long, device=dev)
        for _ in range(math.ceil(self.max_expansions / self.pops)):
            width = int(t.count.max())  # host sync: the open set's used columns
            best, index = t.f[:, :width].topk(min(self.pops, width), dim=1, largest=False)
            live = best.isfinite() & (found < 0).unsqueeze(1)
            goal_hit = live & t.is_goal.gather(1, index)
            first = index.gather(1, goal_hit.float().argmax(1, keepdim=True))[:, 0]
            found = torch.where(goal_hit.any(1), first, found)
            live &= (found < 0).unsqueeze(1)
            searching = live.any(1).nonzero()[:, 0]  # host sync: the worlds still searching
            if searching.numel() == 0:
                break
            t.f.scatter_(1, index, torch.where(live, math.inf, best))  # close the popped
            expansions += live.sum(1)
            index = index[searching]
            parents = t.nodes[searching.unsqueeze(1), index]  # (B', P)
            children = self._expand(parents, index, episode[searching], live[searching])
            self._insert(t, searching, *children)
        exhausted = (found < 0) & ~t.f.isfinite().any(1)
        return found >= 0, exhausted, expansions, self._primitives(t.nodes, found)

    def _expand(self, parents: TensorDict, index: Tensor, episode: Tensor, live: Tensor):
        """Every action from every popped node ``(B, P)``: the children ``(B, P * A)`` as node
        rows, their ``f`` (inf where rejected) and whether each reaches the goal."""
        env, n = self.env, self.env.n_actions
        b, p = parents.batch_size
        base = parents.unsqueeze(-1).expand(b, p, n).reshape(-1)
        current = base.select(*_MODEL_KEYS).clone()
        action = torch.arange(n, device=index.device).repeat(b * p)
        world_episode = episode.repeat_interleave(p * n)
        blocked = ~live.unsqueeze(-1).expand(b, p, n).reshape(-1)
        done = torch.zeros_like(blocked)
        steps = torch.zeros(b * p * n, device=index.device)
        in_margin = torch.zeros_like(steps)
        for _ in range(self.m):  # the primitive's few steps, for all worlds and nodes at once
            nxt, contact, progress = model_step(env, current, action, world_episode)
            moving = ~done
            blocked |= unsafe(contact) & moving
            current = torch.where(moving, nxt, current)
            steps += moving.float()
            margin = contact["robot_in_margin"].float() + contact["follower_in_margin"].float()
            in_margin += margin * moving
            done |= progress.goal
        g = base["g"] + env.dt * (steps + self.margin_weight * in_margin)
        h = torch.where(done, 0.0, self._heuristic(current, world_episode))
        child_f = torch.where(blocked, math.inf, g + self.weight * h)
        parent = index.unsqueeze(-1).expand(b, p, n).reshape(-1)
        current.update({"g": g, "parent": parent, "action": action, "steps": steps.long()})
        return current.reshape(b, p * n), child_f.reshape(b, p * n), done.reshape(b, p * n)

    def _insert(self, t: _Tables, worlds: Tensor, children, child_f, child_goal) -> None:
        """Adds to the tables of ``worlds`` ``(B',)`` the children ``(B', C)`` that claim a new
        key, the cheapest of those that share one."""
        keys = self._key(children)
        claimed = t.claimed.view(-1)[worlds.unsqueeze(1) * self.num_keys + keys]
        ok = child_f.isfinite() & ~claimed
        local, picked = ok.nonzero().unbind(1)
        world, flat_key, flat_f = worlds[local], keys[ok], child_f[ok]
        # the cheapest child per (world, key): sort by f, then stably by the key
        order = flat_f.argsort(stable=True)
        order = order[(world[order] * self.num_keys + flat_key[order]).argsort(stable=True)]
        global_key = world[order] * self.num_keys + flat_key[order]
        first = torch.ones_like(global_key, dtype=torch.bool)
        first[1:] = global_key[1:] != global_key[:-1]
        order = order[first]
        world, flat_key, local, picked = world[order], flat_key[order], local[order], picked[order]
        added = torch.bincount(world, minlength=t.count.shape[0])
        rank = torch.arange(world.numel(), device=keys.device) - (added.cumsum(0) - added)[world]
        slot = t.count[world] + rank
        fits = slot < t.f.shape[1]
        world, flat_key, local, picked = world[fits], flat_key[fits], local[fits], picked[fits]
        slot = slot[fits]
        t.nodes[world, slot] = children[local, picked]
        t.f[world, slot] = child_f[local, picked]
        t.is_goal[world, slot] = child_goal[local, picked]
        t.claimed[world, flat_key] = True
        t.count += torch.bincount(world, minlength=t.count.shape[0])

    def _primitives(self, nodes: TensorDict, found: Tensor) -> Tensor:
        """``(B, D)``: the actions of the primitives from the root to each found goal node."""
        b = found.shape[0]
        rows = torch.arange(b, device=found.device)
        node = found.clamp(min=0)
        chain = []
        while True:  # back along the parents: one iteration per primitive of the longest plan
            active = (found >= 0) & (node > 0)
            if not active.any():
                break
            chain.append(torch.where(active, nodes["action"][rows, node], -1))
            node = torch.where(active, nodes["parent"][rows, node], 0)
        if not chain:
            return torch.full((b, 0), -1, dtype=torch.long, device=found.device)
        actions = torch.stack(chain[::-1], dim=1)
        # the chains have different lengths: shift each world's -1 padding to its end
        pad = (actions < 0).sum(1, keepdim=True)
        positions = (torch.arange(actions.shape[1], device=found.device) + pad) % actions.shape[1]
        return actions.gather(1, positions)

    def _unroll(self, start, episode, primitives, found):
        """Per-step actions and states of the plans, re-simulated from ``start``; a plan ends at
        the step its goal is reached."""
        b = start.batch_size[0]
        actions = primitives.repeat_interleave(self.m, dim=1)
        current = start.select(*_MODEL_KEYS).clone()
        states = [current["state"]]
        done = ~found
        length = torch.zeros(b, dtype=torch.long, device=found.device)
        for t in range(actions.shape[1]):  # one model step per planned step, all worlds at once
            act = actions[:, t]
            live = ~done & (act >= 0)
            nxt, _, progress = model_step(self.env, current, act.clamp(min=0), episode)
            current = torch.where(live, nxt, current)
            states.append(current["state"])
            length += live.long()
            done |= live & progress.goal
            actions[:, t] = torch.where(live, act, -1)
        return actions, torch.stack(states, dim=1), length


def _pad(actions: Tensor, width: int) -> Tensor:
    """``actions`` ``(B, D)`` padded with -1 to ``(B, width)``."""
    return torch.nn.functional.pad(actions, (0, width - actions.shape[1]), value=-1)


_MODEL_KEYS = ("state", "speed", "turn_rate", "level", "target")


@dataclass
class _Tables:
    """A chunk's search: ``nodes`` ``(B, N)`` (the model state, ``g`` [s], ``parent``,
    ``action``, ``steps``; row 0 the start), their ``f`` (inf: closed or unused) and goal flags,
    the ``claimed`` keys ``(B, keys)`` and the node ``count`` ``(B,)``."""

    nodes: TensorDict
    f: Tensor
    is_goal: Tensor
    claimed: Tensor
    count: Tensor

    @classmethod
    def empty(cls, start: TensorDict, capacity: int, num_keys: int) -> _Tables:
        b, dev = start.batch_size[0], start.device
        root = start.select(*_MODEL_KEYS).clone()
        zeros = torch.zeros(b, device=dev)
        root.update(
            {"g": zeros, "parent": zeros.long(), "action": zeros.long() - 1, "steps": zeros.long()}
        )
        return cls(
            nodes=root.unsqueeze(1).expand(b, capacity).clone(),
            f=torch.full((b, capacity), math.inf, device=dev),
            is_goal=torch.zeros(b, capacity, dtype=torch.bool, device=dev),
            claimed=torch.zeros(b, num_keys, dtype=torch.bool, device=dev),
            count=torch.ones(b, dtype=torch.long, device=dev),
        )
