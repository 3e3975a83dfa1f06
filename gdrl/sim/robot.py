"""The robot-cane-follower pair: its parameters (paper Table 1) and its bodies for collision checks."""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import torch
from torch import Tensor

from gdrl.sim import kernels, kinematics
from gdrl.sim.collision import (
    collides,
    disc_points,
    rectangle_points,
    segment_points,
    transform_points,
)
from gdrl.sim.grid import GridStack

__all__ = ["GuidePair", "RobotConfig"]


@dataclass
class RobotConfig:
    """Physical parameters; defaults from the paper's Table 1 where it gives them."""

    length: float = 0.70  # [m] footprint along the heading (Table 1: 700 mm)
    width: float = 0.50  # [m] footprint across (Table 1: 500 mm)
    max_speed: float = 0.36  # [m/s] (Table 1)
    max_accel: float = 0.5  # [m/s^2] speed changes are rate limited by this
    cane_length: float = 1.5  # [m] hitch to follower (Table 1)
    hitch_offset: float | None = None  # [m] behind the centre; None: the rear edge, length / 2
    follower_radius: float = 0.25  # [m] the person, a disc
    # [rad/s] the fastest turn; None: 2 max_speed / width, a differential drive spinning on the
    # spot with its wheels at top speed (1.44 rad/s for Table 1's robot)
    max_turn_rate: float | None = None
    # [rad/s^2] turn-rate changes are rate limited by this; None: 2 max_accel / width, the
    # wheels' acceleration limit turned into a spin (2.0 rad/s^2)
    max_angular_accel: float | None = None
    # [rad] the hitch angle beyond which the cane pulls the person sideways instead of along
    # (a jackknife): 1.35 rad = 77 degrees, with the cane nearly across the robot's heading
    max_hitch_angle: float = 1.35

    @property
    def hitch(self) -> float:
        return self.length / 2 if self.hitch_offset is None else self.hitch_offset

    def steady_hitch_angle(self, turn_radius: float) -> float:
        """[rad] the hitch angle of the follower's steady circle while the robot turns on
        ``turn_radius`` [m] (``>= turn_radius_limit``): ``atan(h / R) + asin(L / sqrt(R^2 + h^2))``,
        from ``phi' = 0`` at ``omega = v / R``."""
        h, length = self.hitch, self.cane_length
        return math.atan2(h, turn_radius) + math.asin(length / math.hypot(turn_radius, h))

    @property
    def turn_rate_limit(self) -> float:
        """[rad/s] ``max_turn_rate``, or a differential drive's on-the-spot limit."""
        return self.max_turn_rate or 2 * self.max_speed / self.width

    @property
    def angular_accel_limit(self) -> float:
        """[rad/s^2] ``max_angular_accel``, or the wheels' acceleration turned into a spin."""
        return self.max_angular_accel or 2 * self.max_accel / self.width

    @property
    def min_extent(self) -> float:
        """The smallest body dimension [m]; a step must not exceed half of it (no tunnelling)."""
        return min(self.width, self.length, 2 * self.follower_radius)

    @property
    def turn_radius_limit(self) -> float:
        """The smallest robot turn radius [m] with a steady follower circle at all."""
        return math.sqrt(max(self.cane_length**2 - self.hitch**2, 0.0))

    def validate(self, prefix: str = "robot") -> None:
        for name in ("length", "width", "max_speed", "max_accel", "cane_length", "follower_radius"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{prefix}.{name} must be > 0, got {getattr(self, name)}")
        if self.hitch < 0:
            raise ValueError(f"{prefix}.hitch_offset must be >= 0 [m], got {self.hitch_offset}")
        for name in ("max_turn_rate", "max_angular_accel"):
            value = getattr(self, name)
            if value is not None and not value > 0:
                raise ValueError(f"{prefix}.{name} must be > 0 or null, got {value}")
        if not 0 < self.max_hitch_angle < math.pi:
            raise ValueError(
                f"{prefix}.max_hitch_angle must be in (0, pi) [rad], got {self.max_hitch_angle}"
            )
        # The follower's disc must clear the robot's footprint when the cane is straight.
        reach = self.hitch - self.length / 2 + self.cane_length - self.follower_radius
        if reach <= 0:
            raise ValueError(
                f"{prefix}.cane_length={self.cane_length} m is too short for the footprint: with "
                f"hitch_offset={self.hitch} m and follower_radius={self.follower_radius} m the "
                f"follower would stand inside the robot (needs cane_length > "
                f"{self.length / 2 - self.hitch + self.follower_radius:.3f} m)"
            )


class GuidePair:
    """Sample points of the robot's rectangle, the follower's disc and (optionally) the cane.

    ``spacing`` is the lattice spacing of the points [m]; pass half the grid resolution or less.
    """

    def __init__(
        self,
        robot: RobotConfig,
        *,
        spacing: float,
        collide_cane: bool = False,
        device: torch.device | str = "cpu",
    ) -> None:
        robot.validate()
        self.robot = robot
        self.collide_cane = collide_cane
        self.robot_points = rectangle_points(robot.length, robot.width, spacing).to(device)
        self.follower_points = disc_points(robot.follower_radius, spacing).to(device)
        # The cane from the hitch to the follower's rim, in the cane's own frame (hitch at 0).
        cane_visible = max(robot.cane_length - robot.follower_radius, spacing)
        self.cane_points = segment_points(cane_visible, spacing).to(device)

    def follower_pose(self, state: Tensor) -> Tensor:
        """``(B, 3)`` follower ``(x, y, theta2)``."""
        xy = kinematics.follower_position(
            state, cane_length=self.robot.cane_length, hitch_offset=self.robot.hitch
        )
        return torch.cat((xy, state[..., 3:4]), dim=-1)

    def collisions(
        self, grids: GridStack, map_index: Tensor, state: Tensor, *, inflated: bool = False,
        backend: str = "auto",
    ) -> tuple[Tensor, Tensor]:  # fmt: skip
        """``(robot, follower)`` collision flags ``(B,)`` for states ``(B, 4)``.

        The cane, when checked, counts as part of the follower: a person whose cane sweeps a
        wall is being led into it. With ``inflated``, the bodies are tested against the inflated
        zone instead: whether each comes within ``safety_margin`` of an obstacle. ``backend``
        as :meth:`contacts`, whose kernel answers both on the CPU (the shield's and the
        lookahead's rollouts ask this of every step of every branch).
        """
        if kernels.on_cpu(backend, state.device):
            # one numba pass reads both grids faster than the tensor code reads one
            # (benchmarks/shield.py); the margin flags are the inflated grid's hits. The kernel
            # takes one map per state: it broadcasts nothing
            if map_index.shape != state.shape[:1]:
                raise ValueError(
                    f"map_index {tuple(map_index.shape)} for states {tuple(state.shape)}"
                )
            hits = kernels.body_contacts(grids, map_index, self._poses(state))
            margin = "_in_margin" if inflated else ""
            return hits[f"robot{margin}"], hits[f"follower{margin}"]
        robot_world, follower_world = self.body_points(state)
        robot = collides(grids, map_index, robot_world, inflated=inflated)
        follower = collides(grids, map_index, follower_world, inflated=inflated)
        return robot, follower

    def body_points(
        self, state: Tensor, follower_pose: Tensor | None = None
    ) -> tuple[Tensor, Tensor]:
        """World sample points of the robot ``(B, N, 2)`` and of the follower (with the cane);
        ``follower_pose``: :meth:`follower_pose` of ``state``, where the caller has it."""
        poses = self._poses(state, follower_pose)
        robot, follower, cane = (transform_points(p, pose) for p, pose in poses)
        if self.collide_cane:
            follower = torch.cat((follower, cane), dim=1)
        return robot, follower

    def contacts(
        self, grids: GridStack, map_index: Tensor, state: Tensor, *, backend: str = "auto",
        follower_pose: Tensor | None = None,
    ) -> dict[str, Tensor]:  # fmt: skip
        """Collisions and margin-zone entries of both bodies from one placement of the points:
        ``robot``, ``follower``, ``robot_in_margin``, ``follower_in_margin``, each ``(B,)``.
        Each body's cells are found once and read from both grids (off the map counts as hit).
        ``backend`` as :func:`gdrl.sim.lidar.cast_rays`: on the CPU, numba's kernel
        (:func:`gdrl.sim.kernels.body_contacts`) by default, this tensor code otherwise.
        ``follower_pose``: :meth:`follower_pose` of ``state``, where the caller has it."""
        if kernels.on_cpu(backend, state.device):
            return kernels.body_contacts(grids, map_index, self._poses(state, follower_pose))
        robot_world, follower_world = self.body_points(state, follower_pose)
        occupied, inflated = grids.occupied.reshape(-1), grids.inflated.reshape(-1)
        out = {}
        for name, points in (("robot", robot_world), ("follower", follower_world)):
            index, inside = grids.flat_index(map_index, points)
            out[name] = (occupied[index] | ~inside).any(dim=-1)
            out[f"{name}_in_margin"] = (inflated[index] | ~inside).any(dim=-1)
        return out

    def _poses(self, state: Tensor, follower_pose: Tensor | None = None):
        """``(body-frame points, pose)`` of the robot, the follower and the cane (no points
        unless it collides): what :meth:`body_points` and the contacts kernel place."""
        if follower_pose is None:
            follower_pose = self.follower_pose(state)
        cane_points, cane_pose = self.cane_points[:0], state[:, :3]
        if self.collide_cane:
            cane_points, cane_pose = self.cane_points, self.cane_pose(state)
        return (
            (self.robot_points, state[:, :3]),
            (self.follower_points, follower_pose),
            (cane_points, cane_pose),
        )

    def cane_pose(self, state: Tensor) -> Tensor:
        """``(B, 3)``: the cane's frame, at the hitch and along the cane heading ``theta2``, in
        which :attr:`cane_points` lie."""
        hitch = kinematics.hitch_position(state, hitch_offset=self.robot.hitch)
        return torch.cat((hitch, state[:, 3:4]), dim=-1)

    def with_cane(self) -> GuidePair:
        """The same pair with the cane checked as part of the follower (``self`` if it is)."""
        if self.collide_cane:
            return self
        checked = copy.copy(self)
        checked.collide_cane = True
        return checked

    def straight_state(self, pose: Tensor) -> Tensor:
        """The state ``(B, 4)`` of robot ``pose`` ``(B, 3)`` with the follower straight behind."""
        return torch.cat((pose, pose[:, 2:3]), dim=-1)

    def to(self, device: torch.device | str) -> GuidePair:
        """The same pair with its sample points on ``device`` (``self`` if already there)."""
        if self.robot_points.device == torch.device(device):
            return self
        moved = copy.copy(self)
        for name in ("robot_points", "follower_points", "cane_points"):
            setattr(moved, name, getattr(self, name).to(device))
        return moved
