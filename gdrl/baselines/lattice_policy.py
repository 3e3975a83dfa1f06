"""The lattice planner as a policy: plan once per episode, execute, re-plan on deviation."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase

from gdrl.baselines.lattice import LatticePlanner, Plan
from gdrl.baselines.lookahead import LookaheadPolicy
from gdrl.baselines.model import model_state
from gdrl.sim.kinematics import wrap_angle

__all__ = ["LatticePolicy"]


class LatticePolicy:
    """Executes :class:`~gdrl.baselines.lattice.LatticePlanner` plans in the env.

    A world gets a plan at its episode's first step. Each step the policy checks that the pair
    is where the plan said it would be (within ``replan_tolerance`` metres and radians) and
    re-plans from where it is when not. A world with no plan, or past its plan's end, is
    driven by the :class:`~gdrl.baselines.LookaheadPolicy` (the lattice never returns a
    colliding plan; :meth:`stats` says how often it had none). ``planned`` (``(B, 1)`` bool)
    says which worlds' actions came from a plan.

    Args:
        env: the :class:`~gdrl.envs.guide_dog.GuideDogEnv` it drives.
        replan_tolerance: [m, rad] deviation from the plan that triggers a new one.
        retry: :class:`LatticePlanner` settings to search again with where a search ran out of
            budget without a plan (not where it proved there is none); ``None``: no second search.
            Searches of other settings find plans for other episodes: on 64 held-out floor plans
            the default settings found 78% of the plans the feasibility oracle's had found.
        **planner: :class:`LatticePlanner` settings.
    """

    knows = "the map, the goal and the exact robot-cane-follower model (a global plan)"

    def __init__(
        self, env, *, replan_tolerance: float = 0.05, retry: dict | None = None, **planner
    ) -> None:
        if not replan_tolerance > 0:
            raise ValueError(f"policy.replan_tolerance must be > 0, got {replan_tolerance}")
        self.env, self.tolerance = env, replan_tolerance
        self.planner = LatticePlanner(env, **planner)
        self.retry = None if retry is None else LatticePlanner(env, **{**planner, **dict(retry)})
        self.fallback = LookaheadPolicy(env)
        self._worlds = 0
        self._plans = []  # the Plan of each planning call, for stats()

    @classmethod
    def for_env(cls, env, **kwargs) -> LatticePolicy:
        return cls(env, **kwargs)

    def _reset_buffers(self, b: int, device) -> None:
        steps = self.env.max_steps
        self._worlds = b
        self._actions = torch.full((b, steps), -1, dtype=torch.long, device=device)
        self._states = torch.zeros(b, steps + 1, 4, device=device)
        self._cursor = torch.zeros(b, dtype=torch.long, device=device)
        self._length = torch.zeros(b, dtype=torch.long, device=device)
        self._episode = torch.full((b,), -1, dtype=torch.long, device=device)
        self._has_plan = torch.zeros(b, dtype=torch.bool, device=device)

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        return self.act(td)

    def act(self, td: TensorDictBase, hold: torch.Tensor | None = None) -> TensorDictBase:
        """The plans' actions for ``td``; the worlds of ``hold`` ``(B,)`` (a caller's, which
        drives them itself for now) are neither re-planned nor moved on in their plans. (Not
        ``__call__``'s: TorchRL reads a callable's parameters as the keys it takes.)"""
        b = td.batch_size[0]
        if b != self._worlds:
            self._reset_buffers(b, td.device)
        rows = torch.arange(b, device=td.device)
        episode = td["episode_index"][:, 0]
        state = torch.cat((td["robot_pose"], td["follower_pose"][:, 2:]), dim=-1)
        step = self._cursor.clamp(max=self._states.shape[1] - 1)
        error = state - self._states[rows, step]
        error[:, 2:] = wrap_angle(error[:, 2:])
        in_plan = self._has_plan & (self._cursor < self._length)
        off = in_plan & (error.abs().amax(-1) > self.tolerance)
        need = (episode != self._episode) | off
        if hold is not None:
            need = need & ~(hold & (episode == self._episode))
        if need.any():  # host sync: planning is a host-scheduled search, not a per-step kernel
            self._replan(td, need.nonzero()[:, 0])
            in_plan = self._has_plan & (self._cursor < self._length)
        planned = self._actions[rows, self._cursor.clamp(max=self._actions.shape[1] - 1)]
        if (~in_plan).any():  # host sync: only then is the fallback's rollout worth its cost
            action = torch.where(in_plan, planned, self.fallback(td.clone())["action"])
        else:
            action = planned
        self._cursor += 1 if hold is None else (~hold).long()
        td.set("action", action)
        td.set("planned", in_plan.unsqueeze(-1))  # False: the fallback chose this action
        return td

    def upcoming(self, steps: int, back: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The next ``steps`` actions of each world's plan ``(B, steps)``, from ``back``
        ``(B,)`` steps before its cursor (1: from the action just taken), -1 past a plan's end,
        and which of them are plan steps; before the first plans, none."""
        if back.shape[0] != self._worlds:
            none = torch.full((back.shape[0], steps), -1, dtype=torch.long, device=back.device)
            return none, none >= 0
        index = (self._cursor - back).unsqueeze(1) + torch.arange(steps, device=back.device)
        real = self._has_plan.unsqueeze(1) & (index < self._length.unsqueeze(1))
        actions = self._actions.gather(1, index.clamp(0, self._actions.shape[1] - 1))
        return actions, real & (actions >= 0)

    def _replan(self, td: TensorDictBase, worlds: torch.Tensor) -> None:
        sub = td[worlds]
        plan = self._search(model_state(sub, self.env), sub["episode_index"][:, 0])
        self._plans.append(plan)
        t = min(plan.actions.shape[1], self._actions.shape[1])
        self._actions[worlds] = -1
        self._actions[worlds, :t] = plan.actions[:, :t]
        self._states[worlds] = plan.states[:, -1:].expand(-1, self._states.shape[1], -1)
        self._states[worlds, : t + 1] = plan.states[:, : t + 1]
        self._length[worlds] = plan.length.clamp(max=t)
        self._cursor[worlds] = 0
        self._episode[worlds] = sub["episode_index"][:, 0]
        self._has_plan[worlds] = plan.found

    def _search(self, start, episode) -> Plan:
        """A plan from ``start`` ``(n,)`` for pool episodes ``episode``, searched again with
        ``retry`` where the first search ran out of budget."""
        plan = self.planner.plan(start, episode)
        again = (~plan.found & ~plan.exhausted).nonzero()[:, 0]
        if self.retry is None or again.numel() == 0:
            return plan
        return _merged(plan, self.retry.plan(start[again], episode[again]), again)

    def stats(self) -> dict[str, float]:
        """Planning so far: ``plans`` made, the fraction ``plan_found_rate`` that reached the goal
        and ``plan_exhausted_rate`` that searched every reachable key without (no plan exists
        within the discretisation), and ``planning_s_per_plan``, the wall time per plan."""
        if not self._plans:
            return {"plans": 0}
        found = torch.cat([p.found for p in self._plans]).float()
        exhausted = torch.cat([p.exhausted for p in self._plans]).float()
        expansions = torch.cat([p.expansions for p in self._plans]).float()
        seconds = sum(p.seconds for p in self._plans)
        return {
            "plans": int(found.numel()),
            "plan_found_rate": float(found.mean()),
            "plan_exhausted_rate": float(exhausted.mean()),
            "plan_expansions_mean": float(expansions.mean()),
            "planning_s_per_plan": seconds / found.numel(),
        }


def _merged(first: Plan, second: Plan, rows: torch.Tensor) -> Plan:
    """``first`` with its ``rows`` replaced by ``second``'s plans (padded to one length)."""
    steps = max(first.actions.shape[1], second.actions.shape[1])

    def actions(p):
        return torch.nn.functional.pad(p.actions, (0, steps - p.actions.shape[1]), value=-1)

    def states(p):
        return torch.cat(
            (p.states, p.states[:, -1:].expand(-1, steps + 1 - p.states.shape[1], -1)), 1
        )

    merged = Plan(
        actions(first),
        states(first),
        first.length.clone(),
        first.found.clone(),
        first.exhausted.clone(),
        first.expansions.clone(),
        first.seconds + second.seconds,
    )
    merged.actions[rows], merged.states[rows] = actions(second), states(second)
    merged.length[rows], merged.found[rows] = second.length, second.found
    merged.exhausted[rows] = second.exhausted
    merged.expansions[rows] += second.expansions
    return merged
