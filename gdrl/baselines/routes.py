"""Routes the pair can drive: local targets along the lattice's plans (``env.route=lattice``).

The global path the pool is built with is the grid's shortest path, inflated by the safety
margin: a robot on it turns round a door jamb as close as the margin lets it, and the person
1.5 m behind on the cane cuts inside the turn, into the jamb. The hybrid-A* lattice
(:class:`~gdrl.baselines.lattice.LatticePlanner`) plans the pair's own route with the env's
model, so that on it the person clears the jambs as well as the robot. With ``env.route=lattice`` the local
targets the agent is shown lie every ``env.target_spacing`` metres along the robot's planned
positions, so the targets lead the pair along a route it is known to be able to drive.

The plans use the feasibility oracle's settings (:data:`gdrl.baselines.feasibility.ORACLE`),
and a drawn pool has been checked by the oracle first (``env.route=lattice`` makes
``env.feasibility=auto`` check every episode), so every drawn episode has had a plan. They are
planned again here, against the same grid targets; the search is batched, and a second search
may miss one the first found (1 of a 256-episode floor-plan pool). A given pool (a frozen
suite's) is routed too. An episode without a plan keeps its targets, and :class:`Routes`
counts them. Only the targets change: the people of ``env.pedestrians.routes=path`` still walk
the global path.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from gdrl.baselines.feasibility import ORACLE
from gdrl.baselines.lattice import LatticePlanner
from gdrl.envs.pools import ROUTE_PLANNERS

__all__ = ["Routes", "lattice_routes", "planned_routes"]

log = logging.getLogger(__name__)


@dataclass
class Routes:
    """What ``env.route`` did to a pool: ``planned`` episodes given targets along their plan,
    ``kept`` without a plan, their grid targets kept, in ``seconds``."""

    planned: int
    kept: int
    seconds: float

    def __str__(self) -> str:
        return (
            f"routes: {self.planned} episodes take their targets along the lattice's plan, "
            f"{self.kept} without one keep the grid's, {self.seconds:.1f} s"
        )


def planned_routes(env) -> tuple[list[np.ndarray | None], np.ndarray]:
    """The robot's planned positions ``(L_e + 1, 2)`` [m] from start to goal for every episode
    of ``env``'s pool, the goal appended (a plan ends within the reach radius of it), and
    ``found`` ``(E,)``; ``None`` for an episode without a plan."""
    pool = env.pool
    plan = LatticePlanner(env, **ORACLE).plan_episodes()
    states = plan.states[..., :2].cpu().numpy()
    length, found = plan.length.cpu().numpy(), plan.found.cpu().numpy()
    goals = pool.goal.cpu().numpy()
    routes = [  # per episode, on the host, once per pool: routes of differing lengths
        np.concatenate((states[e, : length[e] + 1], goals[e : e + 1])) if found[e] else None
        for e in range(pool.num_episodes)
    ]
    return routes, found


def lattice_routes(env) -> Routes:
    """Gives ``env``'s pool local targets along the lattice's plans (module docstring)."""
    began = time.perf_counter()
    routes, found = planned_routes(env)
    # Only the targets change: the starts (and their cached scans) stay, and so do the people's
    # routes (env.pedestrians.routes=path walks the global path, built from the grid's targets).
    env.pool = env.pool.with_routes(routes, env.config.target_spacing)
    report = Routes(int(found.sum()), int((~found).sum()), time.perf_counter() - began)
    log.info("%s", report)
    return report


ROUTE_PLANNERS["lattice"] = lattice_routes
