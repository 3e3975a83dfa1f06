"""Progress along an episode's local targets (the paper's green stars): a pure function of the
pool and the pair's positions, shared by the env's step and by planners that roll out its
dynamics."""

from __future__ import annotations

from dataclasses import dataclass

from torch import Tensor

from gdrl.world.scenarios import ScenarioPool

__all__ = ["TargetProgress", "advance_targets"]


@dataclass
class TargetProgress:
    """How a step went towards the local targets, ``(B,)`` each."""

    index: Tensor  # long: the current target after the step
    distance_before: Tensor  # [m] to the target current before the step
    distance_after: Tensor  # [m] to that same target after it
    reached: Tensor  # bool: that target was reached (or passed)
    goal: Tensor  # bool: the goal was reached without a robot collision


def advance_targets(
    pool: ScenarioPool,
    episode: Tensor,
    index: Tensor,
    old_xy: Tensor,
    new_xy: Tensor,
    *,
    radius: float,
    robot_hit: Tensor,
) -> TargetProgress:
    """Moves each world on to its next local target once the current one is reached.

    A local target is reached within ``radius`` [m], and also counts once passed: the robot is
    nearer the next target than this one is (a target missed by a little would otherwise cost a
    loop back to it). The goal, the last target, must be reached within ``radius``, without a
    robot collision. ``episode``, ``index`` ``(B,)`` long; positions ``(B, 2)`` [m].
    """
    target_before = pool.targets[episode, index]
    distance_before = (target_before - old_xy).norm(dim=-1)
    distance_after = (target_before - new_xy).norm(dim=-1)
    is_last = index >= pool.num_targets[episode] - 1
    following = pool.targets[episode, (index + 1).clamp(max=pool.targets.shape[1] - 1)]
    passed = (following - new_xy).norm(dim=-1) < (following - target_before).norm(dim=-1)
    reached = (distance_after <= radius) | (passed & ~is_last)
    goal = reached & is_last & ~robot_hit
    index = index + (reached & ~is_last).long()
    return TargetProgress(index, distance_before, distance_after, reached, goal)
