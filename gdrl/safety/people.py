"""How a guide pair meets people, per episode, from its trajectories: which body touched a person,
whether the pair was the one moving into them, and how often a person came into its personal space.

The crowd-navigation literature's metrics (CrowdNav's collisions and discomfort, SocNavBench's
personal-space intrusions), for a pair of bodies and a cane: every gap is exact for the robot's
rectangle and the follower's disc, and taken over the cane's sample points (half a cell apart).
"""

from __future__ import annotations

import torch
from torch import Tensor

from gdrl.sim.collision import transform_points
from gdrl.sim.crowd import box_gaps
from gdrl.sim.kinematics import wrap_angle

__all__ = [
    "BODIES",
    "FAR",
    "PERSONAL_SPACE",
    "SEEN_TOLERANCE",
    "body_gaps",
    "nearest_gaps",
    "people_metrics",
    "visible_people",
]

BODIES = ("robot", "cane", "follower")
PERSONAL_SPACE = 0.5  # [m] a person this close to any body of the pair is an intrusion
SEEN_TOLERANCE = 0.1  # [m] below the rim distance a beam may read and still show the person
FAR = 1e6  # [m] where a person the robot does not see is put (finite: no inf - inf in a gap)


def body_gaps(pair, state: Tensor, centres: Tensor, radii: Tensor) -> dict[str, Tensor]:
    """The gap [m] from each body of ``pair`` (a :class:`~gdrl.sim.robot.GuidePair`) in states
    ``state`` ``(B, 4)`` to the rim of each person ``centres`` ``(B, N, 2)``, ``radii``
    ``(B, N)``: ``robot``, ``cane``, ``follower``, ``(B, N)`` each, negative in contact."""
    robot = pair.robot
    follower = pair.follower_pose(state)[:, None, :2]
    cane = transform_points(pair.cane_points, pair.cane_pose(state))
    return {
        "robot": box_gaps(state[:, :3], robot.length / 2, robot.width / 2, centres, radii),
        # the differences themselves, not cdist's matrix product, which rounds by a millimetre
        "cane": (cane.unsqueeze(2) - centres.unsqueeze(1)).norm(dim=-1).amin(dim=1) - radii,
        "follower": (centres - follower).norm(dim=-1) - robot.follower_radius - radii,
    }


def nearest_gaps(pair, state: Tensor, centres: Tensor, radii: Tensor) -> Tensor:
    """``(B, N)``: the gap [m] from each person to the nearest body of the pair in ``state``."""
    return torch.stack(list(body_gaps(pair, state, centres, radii).values())).amin(0)


def visible_people(env, td) -> tuple[Tensor, Tensor, Tensor]:
    """The people the robot of each world of an env output ``td`` sees: positions and
    velocities ``(B, N, 2)`` and radii ``(B, N)``, from the env's ground truth
    (``pedestrian_pose``, ``pedestrian_velocity``), the ones it does not see moved out of reach
    (radius 0, :data:`FAR` away, standing).

    A person is seen within the LiDAR's ``max_range`` where the beam nearest their bearing
    reads at least the distance to their near rim (less :data:`SEEN_TOLERANCE`): a person
    behind a wall, or behind another person, is not seen."""
    pose, people = td["robot_pose"], td["pedestrian_pose"][..., :2]
    radii = env.crowd.radius
    offset = people - pose[:, None, :2]
    distance = offset.norm(dim=-1)
    bearing = torch.atan2(offset[..., 1], offset[..., 0]) - pose[:, None, 2]
    beam = wrap_angle(bearing.unsqueeze(-1) - env.beams).abs().argmin(-1)  # (B, N)
    reading = td["lidar_ranges"].gather(1, beam)
    seen = (distance <= env.lidar.max_range) & (reading >= distance - radii - SEEN_TOLERANCE)
    return (
        torch.where(seen.unsqueeze(-1), people, torch.full_like(people, FAR)),
        torch.where(seen.unsqueeze(-1), td["pedestrian_velocity"], 0.0),
        torch.where(seen, radii, 0.0),
    )


def people_metrics(pair, states: Tensor, people: Tensor, radii: Tensor, within: Tensor, dt: float):
    """Per episode, from pair states ``(n, T + 1, 4)`` and people's positions ``(n, T + 1, N, 2)``
    (the start, then each step), their radii ``(n, N)`` and the episode's steps ``within``
    ``(n, T)``; ``(n,)`` each:

    * ``pedestrian_collision_robot`` / ``_cane`` / ``_follower``: that body touched a person;
    * ``pedestrian_at_fault``: at the first contact the pair's own move closed the gap to the
      person it touched (the person held where they were a step before); False without contact;
    * ``intrusions_per_s``: people entering the personal space (:data:`PERSONAL_SPACE` of any
      body), per second of the episode.
    """
    n, poses, count = people.shape[:3]
    flat_states = states.reshape(n * poses, 4)
    flat_radii = radii.repeat_interleave(poses, dim=0)
    gaps = body_gaps(pair, flat_states, people.reshape(n * poses, count, 2), flat_radii)
    gaps = {k: v.reshape(n, poses, count) for k, v in gaps.items()}
    steps = within.unsqueeze(-1)  # (n, T, 1)
    out = {
        f"pedestrian_collision_{k}": ((g[:, 1:] < 0) & steps).flatten(1).any(1)
        for k, g in gaps.items()
    }
    nearest = torch.stack(list(gaps.values())).amin(0)  # (n, T + 1, N) over the bodies
    out["pedestrian_at_fault"] = _at_fault(pair, states, people, radii, nearest, within)
    near = nearest < PERSONAL_SPACE
    entries = (near[:, 1:] & ~near[:, :-1] & steps).flatten(1).sum(1)
    out["intrusions_per_s"] = entries / (within.sum(1) * dt)
    return out


def _at_fault(pair, states, people, radii, nearest, within) -> Tensor:
    """``(n,)``: whether, at the first step with a contact, the pair's move from the step before
    closed the gap to a person it then touched, that person held at their earlier position."""
    touching = (nearest[:, 1:] < 0) & within.unsqueeze(-1)  # (n, T, N)
    contact = touching.any(-1)
    first = contact.float().argmax(1)  # the step index into 1..T, minus one
    rows = torch.arange(states.shape[0], device=states.device)
    before, after = states[rows, first], states[rows, first + 1]
    person, who = people[rows, first], touching[rows, first]  # (n, N, 2), (n, N)
    old = torch.stack(list(body_gaps(pair, before, person, radii).values())).amin(0)
    new = torch.stack(list(body_gaps(pair, after, person, radii).values())).amin(0)
    closed = (new < old) & who
    return contact.any(1) & closed.any(1)
