"""What the robot senses: the LiDAR scan, the cane angle and the upcoming local targets in its
own frame, with the sensors' noise and, where ``env.perturbations`` asks, their faults."""

from __future__ import annotations

import torch
from torch import Tensor

from gdrl.envs.observations import Percept
from gdrl.sim.lidar import lidar_scan

__all__ = ["Sensing"]


class Sensing:
    """Mixin for :class:`~gdrl.envs.guide_dog.GuideDogEnv`: its sensors."""

    perturb = None  # gdrl.sim.perturbations.Perturbations, where env.perturbations is set

    def _scan(self, poses, map_index, *, noise: bool = True, discs=None):
        return lidar_scan(
            self.pool.grids,
            map_index,
            poses,
            self.beams,
            self.lidar.max_range,
            noise_std=self.lidar.noise_std if noise else 0.0,
            generator=self.rng if noise else None,
            max_iterations=self.lidar.max_iterations,
            compile=self.lidar.compile,
            backend=self.config.backend,
            discs=discs,
        )

    def _add_range_noise(self, ranges):
        if self.lidar.noise_std > 0:
            noise = torch.randn(ranges.shape, generator=self.rng, device=self.device)
            ranges = (ranges + self.lidar.noise_std * noise).clamp(0.0, self.lidar.max_range)
        return self._faulty(ranges)

    def _faulty(self, ranges: Tensor) -> Tensor:
        """The scan with the LiDAR's dropouts and false echoes (``env.perturbations``)."""
        if self.perturb is None:
            return ranges
        return self.perturb.scan(ranges, self.lidar.max_range, self.rng)

    def _upcoming_targets(self) -> Tensor:
        """``(B, K, 2)``: the current local target and the ``observed_targets - 1`` after it
        (the goal repeated past the last)."""
        ahead = torch.arange(self.config.observed_targets, device=self.device)
        last = self.pool.num_targets[self._episode].unsqueeze(1) - 1
        index = torch.minimum(self._target_index.unsqueeze(1) + ahead, last)
        return self.pool.targets[self._episode.unsqueeze(1), index]

    def _percept(self, phi: Tensor) -> Percept:
        """What the robot senses now: LiDAR, the follower from the (noisy, perhaps biased) hitch
        angle ``phi`` ``(B,)`` on a cane it takes for rigid, and the upcoming local targets
        ``(B, K, 2)`` in its own frame."""
        sensed = phi
        if self.cane_sensor.noise_std > 0:
            noise = torch.randn(phi.shape, generator=self.rng, device=self.device)
            sensed = phi + self.cane_sensor.noise_std * noise
        if self.perturb is not None:
            sensed = sensed + self.perturb.cane_bias
        h, length = self.robot.hitch, self.robot.cane_length
        follower = torch.stack((-h - length * torch.cos(sensed), length * torch.sin(sensed)), -1)
        state = self._state
        cos, sin = torch.cos(state[:, 2:3]), torch.sin(state[:, 2:3])
        delta = self._upcoming_targets() - state[:, None, :2]
        targets = torch.stack(
            (cos * delta[..., 0] + sin * delta[..., 1], -sin * delta[..., 0] + cos * delta[..., 1]),
            dim=-1,
        )
        sees = self.crowd is not None and self.observation_type.uses_pedestrians
        people = self.crowd.relative(state, self._speed) if sees else None
        ranges, speed, turn = self._lidar_ranges, self._speed, self._turn_rate
        return Percept(ranges, follower, targets[:, 0], speed, turn, targets, people)

    def _sense(self) -> None:
        """The LiDAR scan from the new poses (with its noise and faults)."""
        poses, map_index = self._state[:, :3], self._map_index()
        # the walls, then the pedestrians in front of them, then the sensor's noise
        discs = None if self.crowd is None else (self.crowd.position, self.crowd.radius)
        self._lidar_ranges = self._faulty(self._scan(poses, map_index, discs=discs))
