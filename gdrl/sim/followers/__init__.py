"""Follower models: the rigid cane of the paper, a compliant handle, a leash and a walking
person with a reaction lag (:mod:`gdrl.sim.followers.models`), one per world or drawn per
episode (:mod:`gdrl.sim.followers.mixture`), and the cane between the hitch and wherever the
person is (:func:`cane_points`).

Example:
    >>> import torch
    >>> from gdrl.sim.followers import FollowerConfig, make_follower
    >>> from gdrl.sim.robot import RobotConfig
    >>> person = make_follower(FollowerConfig(model="leash"), RobotConfig(), 2, "cpu")
    >>> state = torch.zeros(2, 4)
    >>> person.reset(torch.ones(2, dtype=torch.bool), state, torch.zeros(2), None)
    >>> person.pose(state)[:, 0]  # 1.5 m cane behind a 0.35 m hitch
    tensor([-1.8500, -1.8500])
"""

from __future__ import annotations

from torch import Tensor

from gdrl.sim import kinematics
from gdrl.sim.collision import transform_points
from gdrl.sim.followers.config import (
    FOLLOWER_MODELS,
    CompliantConfig,
    FollowerConfig,
    LeashConfig,
    WalkerConfig,
)
from gdrl.sim.followers.mixture import MixedFollower, make_follower
from gdrl.sim.followers.models import (
    CompliantFollower,
    FollowerModel,
    LeashFollower,
    WalkerFollower,
)

__all__ = [
    "FOLLOWER_MODELS",
    "CompliantConfig",
    "CompliantFollower",
    "FollowerConfig",
    "FollowerModel",
    "LeashConfig",
    "LeashFollower",
    "MixedFollower",
    "WalkerConfig",
    "WalkerFollower",
    "cane_points",
    "make_follower",
]


def cane_points(pair, state: Tensor, follower_xy: Tensor | None = None) -> Tensor:
    """World sample points ``(B, N, 2)`` of the cane of ``pair`` (a
    :class:`~gdrl.sim.robot.GuidePair`) in pair states ``state`` ``(B, 4)``: the segment from
    the hitch to the follower's rim. With ``follower_xy`` ``(B, 2)`` (a person who is not where
    the rigid cane puts them) the same points run from the hitch to that person's rim."""
    if follower_xy is None:
        return transform_points(pair.cane_points, pair.cane_pose(state))
    robot = pair.robot
    hitch = kinematics.hitch_position(state, hitch_offset=robot.hitch)
    along = pair.cane_points[:, 0]  # 0 at the hitch to -(L - r) at the rigid person's rim
    fraction = (along / along.min()).view(1, -1, 1)
    gap = hitch - follower_xy
    rim = follower_xy + robot.follower_radius * gap / gap.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    return hitch.unsqueeze(1) + fraction * (rim - hitch).unsqueeze(1)
