"""Actuation and sensing perturbations (``env.perturbations``): what a real robot adds to the
model. Each is a range ``[low, high]`` its value is drawn from, uniformly, per world and
episode (domain randomisation draws wide ranges; a fixed level gives ``low = high``). The
defaults perturb nothing, and then the env does not consult this module at all.

* ``latency`` [steps]: a command takes effect this many decision steps late (the robot holds
  ``IDLE`` until the first arrives).
* ``speed_gain``, ``turn_gain`` [1]: wheel slip; the pair moves at this share of the speed and
  turn rate the robot commands and its odometry reports.
* ``lidar_dropout`` [probability per beam and scan]: the beam returns nothing (its maximum
  range); ``lidar_spurious``: the beam returns a false echo, uniform between 0 and its range.
* ``cane_bias`` [rad]: the cane-angle sensor reads this much off (either sign).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

__all__ = ["PerturbationConfig", "Perturbations"]


@dataclass
class PerturbationConfig:
    latency: tuple[int, int] = (0, 0)
    speed_gain: tuple[float, float] = (1.0, 1.0)
    turn_gain: tuple[float, float] = (1.0, 1.0)
    lidar_dropout: tuple[float, float] = (0.0, 0.0)
    lidar_spurious: tuple[float, float] = (0.0, 0.0)
    cane_bias: tuple[float, float] = (0.0, 0.0)

    @property
    def active(self) -> bool:
        return self != PerturbationConfig()

    def validate(self, prefix: str = "env.perturbations") -> None:
        for name in ("latency", "speed_gain", "turn_gain", "lidar_dropout", "lidar_spurious"):
            pair = getattr(self, name)
            if len(pair) != 2 or not 0 <= pair[0] <= pair[1]:
                raise ValueError(f"{prefix}.{name} must be [low, high], 0 <= low <= high: {pair}")
        if any(int(v) != v for v in self.latency) or self.latency[1] > 10:
            raise ValueError(f"{prefix}.latency must be whole steps in [0, 10], got {self.latency}")
        if not (self.speed_gain[0] > 0 and self.turn_gain[0] > 0):
            raise ValueError(f"{prefix}: speed_gain and turn_gain must be > 0")
        if not self.lidar_dropout[1] + self.lidar_spurious[1] <= 1:
            raise ValueError(
                f"{prefix}: lidar_dropout and lidar_spurious are shares of the beams; their highs "
                f"must sum to at most 1, got {self.lidar_dropout[1]} + {self.lidar_spurious[1]}"
            )
        bias = self.cane_bias
        if len(bias) != 2 or not -1 < bias[0] <= bias[1] < 1:
            raise ValueError(f"{prefix}.cane_bias must be [low, high] within (-1, 1) rad: {bias}")


class Perturbations:
    """Per-world draws of :class:`PerturbationConfig` for ``batch`` worlds, and how each
    perturbs a command, a motion, a scan and the cane sensor."""

    def __init__(self, cfg: PerturbationConfig, batch: int, idle_action: int, device) -> None:
        self.cfg, self.device, self.idle = cfg, torch.device(device), idle_action
        depth = int(cfg.latency[1]) + 1
        self.queue = torch.full((batch, depth), idle_action, dtype=torch.long, device=self.device)
        self.latency = torch.zeros(batch, dtype=torch.long, device=self.device)
        self.speed_gain = torch.ones(batch, device=self.device)
        self.turn_gain = torch.ones(batch, device=self.device)
        self.cane_bias = torch.zeros(batch, device=self.device)
        self.dropout = torch.zeros(batch, 1, device=self.device)
        self.spurious = torch.zeros(batch, 1, device=self.device)

    def reset(self, mask: Tensor, rng) -> None:
        """New draws for worlds ``mask`` ``(B,)``; their queued commands are cleared."""
        c, n = self.cfg, mask.shape[0]

        def uniform(low, high):
            return low + (high - low) * torch.rand(n, generator=rng, device=self.device)

        low, high = int(c.latency[0]), int(c.latency[1])
        drawn = torch.randint(low, high + 1, (n,), generator=rng, device=self.device)
        self.latency = torch.where(mask, drawn, self.latency)
        self.speed_gain = torch.where(mask, uniform(*c.speed_gain), self.speed_gain)
        self.turn_gain = torch.where(mask, uniform(*c.turn_gain), self.turn_gain)
        self.cane_bias = torch.where(mask, uniform(*c.cane_bias), self.cane_bias)
        keep = mask.unsqueeze(-1)
        self.dropout = torch.where(keep, uniform(*c.lidar_dropout).unsqueeze(-1), self.dropout)
        self.spurious = torch.where(keep, uniform(*c.lidar_spurious).unsqueeze(-1), self.spurious)
        self.queue = torch.where(mask.unsqueeze(-1), self.idle, self.queue)

    def delayed(self, action: Tensor) -> Tensor:
        """The command ``(B,)`` that takes effect now, ``latency`` steps after it was sent."""
        self.queue = torch.cat((action.view(-1, 1), self.queue[:, :-1]), dim=1)
        return self.queue.gather(1, self.latency.view(-1, 1)).squeeze(1)

    def scan(self, ranges: Tensor, max_range: float, rng) -> Tensor:
        """``ranges`` ``(B, R)`` with dropped beams at ``max_range`` and false echoes."""
        # one uniform per beam: below the dropout probability the beam is lost; in the next
        # band of width lidar_spurious it echoes, at the uniform's place in that band
        draw = torch.rand(ranges.shape, generator=rng, device=self.device)
        echo = (draw - self.dropout) / self.spurious.clamp_min(1e-12)
        false = (echo >= 0) & (echo < 1) & (self.spurious > 0)
        ranges = torch.where(false, ranges * echo, ranges)
        ranges = torch.where(draw < self.dropout, torch.full_like(ranges, max_range), ranges)
        return ranges
