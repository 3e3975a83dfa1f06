"""The scripted pursuit: a baseline (and the demo's driver) that needs no learning."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase

from gdrl.envs.actions import ActionSet
from gdrl.sim.kinematics import wrap_angle

__all__ = ["PursuitPolicy"]


class PursuitPolicy:
    """Steers towards the current local target: turn while the heading error exceeds ``deadband``,
    otherwise speed up. Ignores obstacles and the follower (they are the agent's job).

    Works for any :class:`ActionSet`: it picks the action whose (turn, speed change) best matches
    the wish, turn first. Reads ``robot_pose`` and ``local_target``; writes ``action``.
    """

    knows = (
        "the local target (from the global path on the map); not the obstacles, nor the follower"
    )

    def __init__(self, action_set: ActionSet, deadband: float = 0.15) -> None:  # [rad]
        self.turn = action_set.turn
        self.speed_change = action_set.speed_change
        self.deadband = deadband

    @classmethod
    def for_env(cls, env, **kwargs) -> PursuitPolicy:
        """The policy for ``env``'s action set (how ``conf/policy/pursuit.yaml`` builds it)."""
        return cls(env.action_set, **kwargs)

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        pose, target = td.get("robot_pose"), td.get("local_target")
        delta = target - pose[..., :2]
        error = wrap_angle(torch.atan2(delta[..., 1], delta[..., 0]) - pose[..., 2])
        wish_turn = torch.where(error.abs() > self.deadband, torch.sign(error), 0.0)
        wish_speed = torch.where(wish_turn == 0, 1, 0)
        score = (
            2 * (self.turn == wish_turn.unsqueeze(-1)).float()
            + (self.speed_change == wish_speed.unsqueeze(-1)).float()
        )
        td.set("action", score.argmax(dim=-1))
        return td
