"""The lattice planner as a pool's feasibility oracle: every checked episode is one the pair is
known to be able to drive, the others replaced by new draws.

An episode is feasible when :class:`~gdrl.baselines.lattice.LatticePlanner` finds a plan from
its start to its goal (``plan_episodes``): robot, cane and follower reach the goal without touching anything or
jackknifing, with the env's own actions and model. An episode without a plan within the
planner's budget is not proven infeasible (only ``exhausted`` ones are), but it is replaced all
the same, so that a pool holds only episodes a plan is known for; :class:`Feasibility` reports
how many were rejected, and how many of those were proven infeasible.

The oracle searches greedier than ``policy=lattice`` (:data:`ORACLE`: heuristic weight 3 and
8,000 expansions, against 1.5 and 20,000): on 64 drawn floor-plan episodes
(``benchmarks/floorplans.py``) it planned in 5.9 s against 12.2 s, and found plans for 42%
against 38% of them.

``env.feasibility`` picks the episodes checked: ``auto`` those of ``floorplan`` (where turning
a rigid cane through a door from a narrow corridor is often impossible), ``all``, or ``none``.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from gdrl.baselines.lattice import LatticePlanner
from gdrl.envs.pools import FEASIBILITY_ORACLES
from gdrl.world.pool import ScenarioPool, cat_pools
from gdrl.world.scenarios import ScenarioError

__all__ = ["Feasibility", "plan_found", "replace_infeasible"]

log = logging.getLogger(__name__)

CHECKED_AUTO = ("floorplan",)
ORACLE = {"heuristic_weight": 3.0, "max_expansions": 8000}  # LatticePlanner settings
_ROUNDS = 10  # replacement rounds before a scenario is given up as (nearly) never feasible


@dataclass
class Feasibility:
    """What the oracle did to a pool: ``checked`` episodes planned (replacement draws
    included), ``rejected`` without a plan, ``exhausted`` of those proven infeasible."""

    checked: int = 0
    rejected: int = 0
    exhausted: int = 0
    rounds: int = 0
    seconds: float = 0.0

    @property
    def rejected_share(self) -> float:
        return self.rejected / max(self.checked, 1)

    def add(self, found: Tensor, exhausted: Tensor) -> None:
        self.checked += int(found.numel())
        self.rejected += int((~found).sum())
        self.exhausted += int(exhausted.sum())

    def __str__(self) -> str:
        return (
            f"feasibility: {self.rejected} of {self.checked} drawn episodes had no lattice plan "
            f"({100 * self.rejected_share:.1f}%; {self.exhausted} proven infeasible) and were "
            f"replaced, {self.rounds} rounds, {self.seconds:.1f} s"
        )


def plan_found(env, pool: ScenarioPool) -> tuple[Tensor, Tensor]:
    """``found`` and ``exhausted`` ``(E,)`` of the lattice's plans for every episode of
    ``pool``, planned in ``env`` (whose pool is ``pool`` meanwhile: the planner reads it)."""
    kept = env.pool
    env.pool = pool
    try:
        plan = LatticePlanner(env, **ORACLE).plan_episodes()
    finally:
        env.pool = kept
    return plan.found.cpu(), plan.exhausted.cpu()


def replace_infeasible(env, mode: str = "auto") -> Feasibility | None:
    """Plans the episodes ``mode`` checks (module docstring) and replaces those without a plan
    by feasible draws of the same scenario, in their places; ``env`` takes the new pool
    (:meth:`~gdrl.envs.guide_dog.GuideDogEnv.use_pool`). ``None`` when nothing is checked."""
    pool = env.pool
    kinds = set(pool.scenario) if mode == "all" else set(pool.scenario) & set(CHECKED_AUTO)
    if not kinds:
        return None
    began, report = time.perf_counter(), Feasibility()
    checked = torch.tensor([s in kinds for s in pool.scenario]).nonzero().squeeze(1)
    found, exhausted = plan_found(env, pool.take(checked))
    report.add(found, exhausted)
    order = torch.arange(pool.num_episodes)
    pieces, size = [pool], pool.num_episodes
    bad = checked[~found].tolist()
    if bad and env.config.start is not None and env.config.goal is not None:
        raise ScenarioError(
            f"env.feasibility: env.start -> env.goal has no lattice plan ({report})"
        )
    while bad and report.rounds < _ROUNDS:  # a few rounds, each a batched plan of many draws
        report.rounds += 1
        for kind in sorted({pool.scenario[i] for i in bad}):
            slots = [i for i in bad if pool.scenario[i] == kind]
            seed = int(np.random.SeedSequence((env.pool_seed, report.rounds)).generate_state(1)[0])
            extra = env.draw_pool(kind, 2 * len(slots) + 2, seed)
            found, exhausted = plan_found(env, extra)
            report.add(found, exhausted)
            good = found.nonzero().squeeze(1)[: len(slots)]
            order[slots[: len(good)]] = size + good
            pieces.append(extra)
            size += extra.num_episodes
            bad = [i for i in bad if i not in slots[: len(good)]]
    if bad:
        raise ScenarioError(
            f"env.feasibility: {len(bad)} episodes of {sorted(kinds)} still had no lattice plan "
            f"after {report.rounds} rounds of new draws ({report}); make the passages wider"
        )
    if len(pieces) > 1:
        env.use_pool(cat_pools(pieces).take(order))
    report.seconds = time.perf_counter() - began
    log.info("%s", report)
    return report


FEASIBILITY_ORACLES["lattice"] = replace_infeasible
