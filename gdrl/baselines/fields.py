"""Per-episode goal-distance fields on the map, for planners that know it."""

from __future__ import annotations

import numpy as np
import torch

from gdrl.world.planning import GridPlanner

__all__ = ["UNREACHABLE", "goal_distance_fields"]

UNREACHABLE = 1e4  # [m] the field's value where the goal cannot be reached


def goal_distance_fields(env, *, inflation_cost: float = 10.0) -> torch.Tensor:
    """``(E, H, W)``: per pool episode of ``env``, the path cost [m] from every cell of its map to
    its goal on the global planner's costmap (:class:`~gdrl.world.planning.GridPlanner`, the robot's
    half width as the lethal radius; ``UNREACHABLE`` where there is no path).

    With ``inflation_cost=0`` it is the geodesic distance through the cells the robot's centre
    can cross, a lower bound on the robot's path length; with the planner's default it also grows
    near obstacles. The episode indexes the result as a map index indexes the grids (same cells).
    """
    pool = env.pool
    grids = pool.grids
    occupied = grids.occupied.cpu().numpy()
    distance = grids.distance.cpu().numpy()
    planners = {}
    fields = []
    for episode in range(pool.num_episodes):  # one Dijkstra per episode, when a policy is built
        m = int(pool.map_index[episode])
        if m not in planners:
            planners[m] = GridPlanner(
                occupied[m],
                distance[m],
                resolution=grids.resolution,
                origin=grids.origin,
                lethal_radius=env.robot.width / 2,
                inflation_cost=inflation_cost,
            )
        planner = planners[m]
        goal = planner.cell_of(pool.goal[episode].cpu().numpy())
        planner.allow(goal)
        cost, _ = planner.distances_from(goal)
        fields.append(np.where(np.isfinite(cost), cost, UNREACHABLE))
    return torch.as_tensor(np.stack(fields), dtype=torch.float32, device=env.device)
