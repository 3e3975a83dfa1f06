"""Observation kinds, HighwayEnv style: each is a class with its specs and its ``observe()``.

The env senses once per step into a :class:`Percept` (what the robot knows, in its own frame);
an observation kind turns that into the tensors the agent reads. A new observation (say, one
with pedestrians) is a new class registered with :func:`register_observation`, selected with
``env.observation=NAME``; the env's step is untouched.

Built-in kinds:

* ``vector``: ``"observation"`` ``(B, R + 7)`` in [-1, 1]: LiDAR ranges / ``lidar.observation_range``
  clipped to 1; the follower's position in the robot frame (from the sensed hitch angle) /
  (cane + hitch); speed / its top level; turn rate / its top value; the local target's
  direction in the robot frame (cos, sin) and its distance / ``lidar.observation_range``
  clipped to 1; with ``env.observed_targets=K``, the same three for each of the next ``K - 1``
  local targets (``(B, R + 7 + 3 (K - 1))``).
* ``vector_clearance``: ``vector``, then how close the follower stands to what the scan sees:
  the gap from the follower's disc to the nearest LiDAR return / ``lidar.observation_range``
  (clipped to [-1, 1]), and the direction (cos, sin) from the follower to that return, in the
  robot frame (``(B, R + 10)``). Both come from the scan and the sensed hitch angle, so a robot
  can compute them too.
* ``vector_pedestrians``: ``vector``, then the ``observed_pedestrians`` nearest people the robot
  sees (``env.pedestrian_visibility``: within range and line of sight of the LiDAR, or everyone),
  each one's position and velocity relative to the robot, in the robot frame (``(B, R + 7 + 4K)``).
* ``frames``: ``"pixels"`` ``(B, 1, S, S)`` uint8, the paper's egocentric situation-assessment
  image (:mod:`gdrl.sim.raster`); :func:`gdrl.make_env` stacks ``frame_stack`` of them. With
  ``env.frame_pair_state`` also ``"pair_state"`` ``(B, 4)``: the pair's part of ``vector`` (the
  follower's position, speed, turn rate), the current step's, not stacked.

With ``env.observation_history=K`` a vector kind goes out as the last ``K`` vectors side by side
as well, ``"observation_stack"`` (:func:`gdrl.envs.factory.history_stacker`): motion seen in the
scans, with no ground truth of people.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch
from torch import Tensor
from torchrl.data import Bounded, TensorSpec

from gdrl.sim.lidar import beam_angles
from gdrl.sim.raster import EgocentricRaster

if TYPE_CHECKING:
    from gdrl.envs.config import GuideDogConfig

__all__ = [
    "OBSERVATION_TYPES",
    "FramesObservation",
    "ObservationType",
    "Percept",
    "VectorClearanceObservation",
    "VectorObservation",
    "VectorPedestriansObservation",
    "register_observation",
]


@dataclass
class Percept:
    """What the robot senses after a step, for ``B`` worlds, in its own frame (x ahead, y left).

    Its sensors, not ground truth: the LiDAR with its noise, the follower from the noisy hitch
    angle. The local target is known (the robot's planner places it).
    """

    lidar_ranges: Tensor  # (B, R) [m]
    follower: Tensor  # (B, 2) [m] the follower's position
    target: Tensor  # (B, 2) [m] the current local target
    speed: Tensor  # (B,) [m/s]
    turn_rate: Tensor  # (B,) [rad/s]
    targets: Tensor | None = None  # (B, K, 2) [m] the current local target and the next ones
    # with pedestrians: (B, N, 4) each one's position [m] and velocity [m/s] in the robot frame
    pedestrians: Tensor | None = None


class ObservationType:
    """An observation kind for worlds of ``config``.

    ``speed_scale`` [m/s] and ``turn_rate_scale`` [rad/s] are the largest speed and turn rate the
    action set commands (to normalise by). A kind that reads :attr:`Percept.pedestrians` sets
    ``uses_pedestrians``; for the others the env does not compute them.
    """

    uses_pedestrians: bool = False

    def __init__(
        self,
        config: GuideDogConfig,
        *,
        speed_scale: float,
        turn_rate_scale: float,
        device: torch.device,
    ) -> None:
        self.config = config
        self.speed_scale = speed_scale
        self.turn_rate_scale = turn_rate_scale
        self.device = device

    def specs(self, batch_size: torch.Size) -> dict[str, TensorSpec]:
        """The spec of each key :meth:`observe` writes, batch dims first."""
        raise NotImplementedError

    def observe(self, percept: Percept) -> dict[str, Tensor]:
        """The observation tensors of ``percept``, one per key of :meth:`specs`."""
        raise NotImplementedError

    def pair(self, percept: Percept) -> Tensor:
        """``(B, 4)`` in [-1, 1]: the follower's position / (cane + hitch), speed and turn rate
        / their scales."""
        reach = self.config.robot.cane_length + self.config.robot.hitch
        return torch.cat(
            (
                # at most 1 in exact maths; the clamp catches float32's last bit (a fuzzed case)
                (percept.follower / reach).clamp(-1.0, 1.0),
                (percept.speed / self.speed_scale).unsqueeze(-1),
                (percept.turn_rate / self.turn_rate_scale).unsqueeze(-1),
            ),
            dim=-1,
        )


OBSERVATION_TYPES: dict[str, type[ObservationType]] = {}


def register_observation(name: str):
    """Class decorator: makes an :class:`ObservationType` selectable as ``env.observation=name``."""

    def decorate(cls: type[ObservationType]) -> type[ObservationType]:
        if name in OBSERVATION_TYPES and OBSERVATION_TYPES[name] is not cls:
            raise ValueError(f"observation {name!r} is already registered")
        OBSERVATION_TYPES[name] = cls
        return cls

    return decorate


@register_observation("vector")
class VectorObservation(ObservationType):
    """LiDAR, follower, speed, turn rate and target as one vector (module docstring)."""

    extra = 7  # follower (2), speed, turn rate, target direction (2) and distance

    def specs(self, batch_size):
        size = self.config.lidar.beams + self.extra + 3 * (self.config.observed_targets - 1)
        return {"observation": Bounded(-1.0, 1.0, (*batch_size, size), device=self.device)}

    def observe(self, percept):
        cfg = self.config
        scale = cfg.lidar.obs_range
        targets = percept.target.unsqueeze(1) if percept.targets is None else percept.targets
        targets = targets[:, : cfg.observed_targets]
        distance = targets.norm(dim=-1, keepdim=True).clamp_min(1e-6)
        # per target: direction (cos, sin) in the robot frame and distance, the current first
        where = torch.cat((targets / distance, (distance / scale).clamp(max=1.0)), dim=-1)
        vector = torch.cat(
            ((percept.lidar_ranges / scale).clamp(max=1.0), self.pair(percept), where.flatten(1)),
            dim=-1,
        )
        return {"observation": vector}


@register_observation("vector_clearance")
class VectorClearanceObservation(VectorObservation):
    """``vector``, then the follower's gap to the nearest LiDAR return and the direction to it
    (module docstring): the geometry a corner's cut-in depends on, read off the scan once
    rather than left for the network to find among the beams."""

    def __init__(self, config, **kwargs) -> None:
        super().__init__(config, **kwargs)
        angles = beam_angles(config.lidar.beams, device=self.device)
        self.beam_directions = torch.stack((torch.cos(angles), torch.sin(angles)), dim=-1)

    def specs(self, batch_size):
        spec = super().specs(batch_size)["observation"]
        size = spec.shape[-1] + 3
        return {"observation": Bounded(-1.0, 1.0, (*batch_size, size), device=self.device)}

    def observe(self, percept):
        cfg = self.config
        vector = super().observe(percept)["observation"]
        returns = percept.lidar_ranges.unsqueeze(-1) * self.beam_directions  # (B, R, 2)
        offset = returns - percept.follower.unsqueeze(1)
        distance = offset.norm(dim=-1)
        nearest, beam = distance.min(dim=-1)
        direction = offset.gather(1, beam[:, None, None].expand(-1, 1, 2)).squeeze(1)
        direction = direction / nearest.clamp_min(1e-6).unsqueeze(-1)
        gap = (nearest - cfg.robot.follower_radius) / cfg.lidar.obs_range
        return {"observation": torch.cat((vector, gap.clamp(-1.0, 1.0)[:, None], direction), -1)}


@register_observation("frames")
class FramesObservation(ObservationType):
    """The paper's egocentric image of the LiDAR hits, the follower and the target."""

    uses_pedestrians = True  # it draws them

    def __init__(self, config, **kwargs) -> None:
        super().__init__(config, **kwargs)
        self.raster = EgocentricRaster(
            size=config.frame_size,
            extent=config.frame_extent,
            num_beams=config.lidar.beams,
            max_range=config.lidar.max_range,
            follower_radius=config.robot.follower_radius,
            target_radius=0.3,
            pedestrian_radius=config.pedestrians.radius[1],
            device=self.device,
            backend=config.backend,
        )

    def specs(self, batch_size):
        s = self.config.frame_size
        shape = (*batch_size, 1, s, s)
        specs = {"pixels": Bounded(0, 255, shape, dtype=torch.uint8, device=self.device)}
        if self.config.frame_pair_state:
            specs["pair_state"] = Bounded(-1.0, 1.0, (*batch_size, 4), device=self.device)
        return specs

    def observe(self, percept):
        out = {
            "pixels": self.raster.render(
                percept.lidar_ranges,
                percept.follower,
                percept.target,
                None if percept.pedestrians is None else percept.pedestrians[..., :2],
            )
        }
        if self.config.frame_pair_state:
            out["pair_state"] = self.pair(percept)
        return out


SIGHT_TOLERANCE = 0.1  # [m] a beam this much short of a person's near side still sees them


@register_observation("vector_pedestrians")
class VectorPedestriansObservation(VectorObservation):
    """``vector``, then the ``observed_pedestrians`` nearest pedestrians the robot sees, nearest
    first: each one's position / ``lidar.observation_range`` and velocity relative to the robot /
    the fastest preferred speed, in the robot frame, each clipped to [-1, 1]; zeros where it sees
    fewer. Positions and velocities are ground truth, gated by sight (:meth:`visible`)."""

    uses_pedestrians = True

    def specs(self, batch_size):
        spec = super().specs(batch_size)["observation"]
        size = spec.shape[-1] + 4 * self.config.observed_pedestrians
        return {"observation": Bounded(-1.0, 1.0, (*batch_size, size), device=self.device)}

    def observe(self, percept):
        cfg = self.config
        vector = super().observe(percept)["observation"]
        k = cfg.observed_pedestrians
        people = percept.pedestrians
        if people is None:
            people = torch.zeros(vector.shape[0], 0, 4, device=vector.device)
        distance = people[..., :2].norm(dim=-1)
        seen = self.visible(people, percept.lidar_ranges, distance)
        order = torch.where(seen, distance, torch.inf).argsort(dim=-1)[:, :k]
        nearest = people.gather(1, order.unsqueeze(-1).expand(-1, -1, 4))
        scale = nearest.new_tensor([cfg.lidar.obs_range] * 2 + [cfg.pedestrians.speed[1]] * 2)
        nearest = (nearest / scale).clamp(-1.0, 1.0) * seen.gather(1, order).unsqueeze(-1)
        nearest = torch.nn.functional.pad(nearest, (0, 0, 0, k - nearest.shape[1]))
        return {"observation": torch.cat((vector, nearest.flatten(1)), dim=-1)}

    def visible(self, people: Tensor, ranges: Tensor, distance: Tensor | None = None) -> Tensor:
        """``(B, N)`` bool: whom the robot sees (``env.pedestrian_visibility``). ``scan``: within
        ``lidar.observation_range`` and not behind what the beam nearest their bearing hits
        (its range reaches their near side, less ``SIGHT_TOLERANCE`` for the noise)."""
        cfg = self.config
        if cfg.pedestrian_visibility == "all":
            return torch.ones(people.shape[:2], dtype=torch.bool, device=people.device)
        xy = people[..., :2]
        distance = xy.norm(dim=-1) if distance is None else distance  # (B, N) [m]
        beams = ranges.shape[-1]
        bearing = torch.atan2(xy[..., 1], xy[..., 0]) % (2 * math.pi)
        beam = torch.round(bearing * (beams / (2 * math.pi))).long() % beams
        near_side = distance - cfg.pedestrians.radius[1] - SIGHT_TOLERANCE
        return (distance <= cfg.lidar.obs_range) & (ranges.gather(1, beam) >= near_side)
