"""The guide pair as obstacles people see and keep clear of: the robot's rectangle, the cane and
the follower's disc, and the exact gap and normal from a person to each.

:class:`PairBodies` holds them for ``B`` worlds; :func:`nearest` gives, for people ``(B, N)``,
the gap from each person's rim to each body, the unit normal from the body to the person, and
the body's velocity there ``(B, N, 3)`` (body 0 the robot, 1 the cane, 2 the follower). A crowd
model reads these as it reads another person: a disc's rim is a body's surface.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from gdrl.sim import kinematics

__all__ = ["PairBodies", "nearest"]

BODY_NAMES = ("robot", "cane", "follower")


@dataclass
class PairBodies:
    """The pair's bodies in ``B`` worlds: the robot's rectangle at ``pose`` ``(B, 3)`` with half
    sizes ``half`` (along, across) [m], moving at ``velocity`` ``(B, 2)``; the cane from ``hitch``
    to ``follower`` ``(B, 2)`` (a segment, no width); the follower, a disc of ``follower_radius``
    at ``follower`` moving at ``follower_velocity`` ``(B, 2)``. The cane moves as the straight
    line between the hitch (at the robot's ``velocity``) and the follower."""

    pose: Tensor
    half: tuple[float, float]
    velocity: Tensor
    hitch: Tensor
    follower: Tensor
    follower_velocity: Tensor
    follower_radius: float
    cane_length: float  # [m] hitch to the follower's centre

    @classmethod
    def between(cls, pair, before: Tensor, after: Tensor, dt: float) -> PairBodies:
        """The bodies of ``pair`` (a :class:`~gdrl.sim.robot.GuidePair`) in states ``after``
        ``(B, 4)``, moving at their mean velocity since ``before``, ``dt`` seconds earlier."""
        robot = pair.robot
        old, new = pair.follower_pose(torch.stack((before, after))).unbind(0)
        hitch = kinematics.hitch_position(after, hitch_offset=robot.hitch)
        return cls(
            pose=after[:, :3],
            half=(robot.length / 2, robot.width / 2),
            velocity=(after[:, :2] - before[:, :2]) / dt,
            hitch=hitch,
            follower=new[:, :2],
            follower_velocity=(new - old)[:, :2] / dt,
            follower_radius=robot.follower_radius,
            cane_length=robot.cane_length,
        )

    def rows(self, rows: Tensor) -> PairBodies:
        """The bodies of worlds ``rows`` only."""
        return PairBodies(
            self.pose[rows], self.half, self.velocity[rows], self.hitch[rows],
            self.follower[rows], self.follower_velocity[rows], self.follower_radius,
            self.cane_length,
        )  # fmt: skip


def nearest(bodies: PairBodies, centres: Tensor, radii: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """For discs ``centres`` ``(B, N, 2)``, ``radii`` ``(B, N)``: the gap [m] from each rim to
    each body ``(B, N, 3)`` (negative: overlapping), the unit normal from the body's nearest
    point towards the centre ``(B, N, 3, 2)`` and the body's velocity there ``(B, N, 3, 2)``."""
    box_gap, box_normal = _box(bodies.pose, bodies.half, centres)
    cane_gap, cane_normal, along = _segment(bodies.hitch, bodies.follower, centres)
    offset = centres - bodies.follower.unsqueeze(1)
    distance = offset.norm(dim=-1)
    disc_normal = offset / distance.unsqueeze(-1).clamp_min(1e-9)
    gap = torch.stack((box_gap, cane_gap, distance - bodies.follower_radius), dim=-1)
    normal = torch.stack((box_normal, cane_normal, disc_normal), dim=2)
    robot_v, follower_v = bodies.velocity.unsqueeze(1), bodies.follower_velocity.unsqueeze(1)
    cane_v = robot_v + along.unsqueeze(-1) * (follower_v - robot_v)
    velocity = torch.stack((robot_v.expand_as(centres), cane_v, follower_v.expand_as(centres)), 2)
    return gap - radii.unsqueeze(-1), normal, velocity


def _box(pose: Tensor, half: tuple[float, float], points: Tensor) -> tuple[Tensor, Tensor]:
    """The signed distance ``(B, N)`` from a rectangle at ``pose`` ``(B, 3)`` to ``points``
    ``(B, N, 2)`` and its unit gradient (outward; the nearest side's normal inside)."""
    cos, sin = torch.cos(pose[:, 2:3]), torch.sin(pose[:, 2:3])
    offset = points - pose[:, None, :2]
    local = torch.stack(
        (cos * offset[..., 0] + sin * offset[..., 1], -sin * offset[..., 0] + cos * offset[..., 1]),
        dim=-1,
    )
    size = torch.tensor(half, dtype=points.dtype, device=points.device)
    excess = local.abs() - size  # per axis, how far outside that pair of sides
    outside = excess.clamp_min(0)
    out_norm = outside.norm(dim=-1)
    inside = excess.amax(dim=-1).clamp_max(0)
    # outside: along the clamped offset; inside: the axis of the nearest side
    side = torch.nn.functional.one_hot(excess.argmax(dim=-1), 2).to(points.dtype)
    direction = torch.where((out_norm > 0).unsqueeze(-1), outside, side) * local.sign()
    direction = direction / direction.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    world = torch.stack(
        (cos * direction[..., 0] - sin * direction[..., 1],
         sin * direction[..., 0] + cos * direction[..., 1]), dim=-1,
    )  # fmt: skip
    return out_norm + inside, world


def _segment(start: Tensor, end: Tensor, points: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """The distance ``(B, N)`` from the segments ``start`` -> ``end`` ``(B, 2)`` to ``points``
    ``(B, N, 2)``, the unit normal from the nearest point to each point, and where along the
    segment that nearest point lies (0 at ``start``, 1 at ``end``)."""
    axis = (end - start).unsqueeze(1)
    offset = points - start.unsqueeze(1)
    along = (offset * axis).sum(-1) / axis.square().sum(-1).clamp_min(1e-12)
    along = along.clamp(0, 1)
    away = offset - along.unsqueeze(-1) * axis
    distance = away.norm(dim=-1)
    return distance, away / distance.unsqueeze(-1).clamp_min(1e-9), along
