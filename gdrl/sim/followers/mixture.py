"""``env.follower.model=mixed``: one of several follower models per world, drawn per episode
(domain randomisation of the person), and the factory of every model."""

from __future__ import annotations

import torch
from torch import Tensor

from gdrl.sim.followers.config import FollowerConfig
from gdrl.sim.followers.models import (
    CompliantFollower,
    FollowerModel,
    LeashFollower,
    WalkerFollower,
)

__all__ = ["MixedFollower", "make_follower"]

_MODELS = {
    "rigid": FollowerModel,
    "compliant": CompliantFollower,
    "leash": LeashFollower,
    "walker": WalkerFollower,
}


class MixedFollower(FollowerModel):
    """Every model of ``cfg.mixture`` steps every world; each world reads the one it drew."""

    name = "mixed"

    def __init__(self, cfg: FollowerConfig, robot, batch: int, device) -> None:
        super().__init__(cfg, robot, batch, device)
        self.models = [_MODELS[name](cfg, robot, batch, device) for name in cfg.mixture]
        self.choice = torch.zeros(batch, dtype=torch.long, device=self.device)

    def reset(self, mask, state, speed, rng) -> None:
        drawn = torch.randint(len(self.models), mask.shape, generator=rng, device=self.device)
        self.choice = torch.where(mask, drawn, self.choice)
        for model in self.models:
            model.reset(mask, state, speed, rng)

    def step(self, before, after, dt, rng) -> None:
        for model in self.models:  # a few models, each over all worlds at once
            model.step(before, after, dt, rng)

    def pose(self, state: Tensor) -> Tensor:
        poses = torch.stack([model.pose(state) for model in self.models])  # (M, B, 3)
        return poses.gather(0, self.choice.view(1, -1, 1).expand(1, -1, 3)).squeeze(0)

    def token(self) -> tuple:
        return (self.choice, *(t for model in self.models for t in model.token()))


def make_follower(cfg: FollowerConfig, robot, batch: int, device) -> FollowerModel:
    """The model ``cfg.model`` for ``batch`` worlds of ``robot``
    (a :class:`~gdrl.sim.robot.RobotConfig`)."""
    if cfg.model == "mixed":
        return MixedFollower(cfg, robot, batch, device)
    return _MODELS[cfg.model](cfg, robot, batch, device)
