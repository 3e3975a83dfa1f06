"""Helbing, Farkas and Vicsek's social force with body contact (``env.pedestrians.model=hfv``),
batched over worlds, people and bodies, with the pair's bodies as obstacles.

D. Helbing, I. Farkas and T. Vicsek, "Simulating dynamical features of escape panic", Nature
407, 487 (2000), eqs. (1)-(3). A person ``i`` of mass ``m`` accelerates by

* ``m (v0 e - v) / tau`` towards their goal at their preferred speed;
* from every other person ``j`` at distance ``d`` (normal ``n`` from ``j`` to ``i``, tangent
  ``t``, radii summed ``r``): ``(A exp((r - d) / B) + k g(r - d)) n + kappa g(r - d) dv_t t``,
  ``g(x) = max(x, 0)``, ``dv_t = (v_j - v_i) . t``: a repulsion that grows as bodies near, and
  under contact a body force and a sliding friction;
* from walls, the same with the wall's distance and normal (the map's distance field) and the
  wall at rest;
* from the guide pair's bodies (:mod:`gdrl.sim.people.bodies`: the robot's rectangle, the cane,
  the follower's disc), the same with their gaps, normals and velocities, so people keep clear of
  the whole pair, not of a point on it.

HFV integrate with millisecond steps, which a batched simulator cannot afford; at gdrl's
substeps (0.25 s) the body force would overshoot, so a substep's move that would deepen an
overlap with a wall, a person or a body of the pair is not made (the person stops), and the force
pushes overlapping bodies apart (:func:`gdrl.sim.people.walk.euler_walk`).

The distance force is radial: a person heading at a standing body slows and stops in front of it
rather than turning aside (measured in ``docs/world.md``); :mod:`gdrl.sim.people.powerlaw`
anticipates.

``pysocialforce`` and ``PedSim`` implement such models one scene at a time; gdrl steps thousands
of worlds at once on any device, so the model is tensor code.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from gdrl.sim.people.bodies import PairBodies, nearest
from gdrl.sim.people.walk import euler_walk

__all__ = ["HFVConfig", "hfv_accelerations", "hfv_integrate"]

EXPONENT_FLOOR = -50.0  # exp(-50) = 2e-22: far pairs' forces vanish without subnormal floats


@dataclass
class HFVConfig:
    """``env.pedestrians.hfv``: the constants of Helbing, Farkas & Vicsek (2000), their values."""

    mass: float = 80.0  # [kg] m
    repulsion: float = 2000.0  # [N] A
    repulsion_range: float = 0.08  # [m] B
    body_stiffness: float = 1.2e5  # [kg/s^2] k, the body force under contact
    sliding_friction: float = 2.4e5  # [kg/(m s)] kappa, the sliding friction under contact

    def validate(self, prefix: str = "env.pedestrians.hfv") -> None:
        for name in ("mass", "repulsion_range"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{prefix}.{name} must be > 0, got {getattr(self, name)}")
        for name in ("repulsion", "body_stiffness", "sliding_friction"):
            if getattr(self, name) < 0:
                raise ValueError(f"{prefix}.{name} must be >= 0, got {getattr(self, name)}")


def contact_force(normal: Tensor, overlap: Tensor, slip: Tensor, cfg: HFVConfig) -> Tensor:
    """HFV's force per unit mass [m/s^2] ``(..., 2)`` on a body from another: ``normal``
    ``(..., 2)`` points from the other to it, ``overlap`` ``(...)`` is the radii's sum minus
    the distance [m] (negative apart), ``slip`` ``(..., 2)`` the other's velocity minus its own."""
    exponent = (overlap / cfg.repulsion_range).clamp(EXPONENT_FLOOR, -EXPONENT_FLOOR)
    touching = overlap.clamp_min(0)
    push = cfg.repulsion * torch.exp(exponent) + cfg.body_stiffness * touching
    tangent = torch.stack((-normal[..., 1], normal[..., 0]), dim=-1)
    slide = cfg.sliding_friction * touching * (slip * tangent).sum(-1)
    return (push.unsqueeze(-1) * normal + slide.unsqueeze(-1) * tangent) / cfg.mass


def hfv_accelerations(
    position: Tensor,
    velocity: Tensor,
    goal: Tensor,
    speed: Tensor,
    radius: Tensor,
    *,
    relaxation_time: float,
    cfg: HFVConfig,
    bodies: PairBodies | None,
    wall_distance: Tensor,
    wall_normal: Tensor,
) -> Tensor:
    """The acceleration ``(B, N, 2)`` [m/s^2] of each person: ``position``, ``velocity``,
    ``goal`` ``(B, N, 2)``, preferred ``speed`` and ``radius`` ``(B, N)``; ``wall_distance``
    ``(B, N)`` [m] from each centre to the nearest obstacle and ``wall_normal`` ``(B, N, 2)``
    away from it; ``bodies`` the pair's (None: an invisible pair)."""
    to_goal = goal - position
    direction = to_goal / to_goal.norm(dim=-1, keepdim=True).clamp_min(1e-6)
    accel = (speed.unsqueeze(-1) * direction - velocity) / relaxation_time
    offset = position.unsqueeze(2) - position.unsqueeze(1)  # (B, N, N, 2), i minus j
    distance = offset.norm(dim=-1)
    normal = offset / distance.unsqueeze(-1).clamp_min(1e-9)
    overlap = radius.unsqueeze(2) + radius.unsqueeze(1) - distance
    slip = velocity.unsqueeze(1) - velocity.unsqueeze(2)  # v_j - v_i
    force = contact_force(normal, overlap, slip, cfg)
    n = position.shape[1]
    self_pair = torch.eye(n, dtype=torch.bool, device=position.device).unsqueeze(-1)
    accel = accel + force.masked_fill(self_pair, 0.0).sum(dim=2)
    accel = accel + contact_force(wall_normal, radius - wall_distance, -velocity, cfg)
    if bodies is not None:
        gap, body_normal, body_velocity = nearest(bodies, position, radius)
        slip = body_velocity - velocity.unsqueeze(2)
        accel = accel + contact_force(body_normal, -gap, slip, cfg).sum(dim=2)
    return accel


def hfv_integrate(
    position, velocity, goal, speed, radius, map_index, bodies, dt, *, cfg, grids, lookup,
    normal,
):  # fmt: skip
    """The HFV walk for all worlds (``cfg`` a :class:`~gdrl.sim.crowd.PedestrianConfig`,
    ``lookup(field, map_index, points)`` the grid read): the new ``(position, velocity)`` after
    :func:`gdrl.sim.people.walk.euler_walk`'s substeps."""

    def accelerate(at, moving):
        return hfv_accelerations(
            at, moving, goal, speed, radius,
            relaxation_time=cfg.relaxation_time, cfg=cfg.hfv, bodies=bodies,
            # the distance field runs between cell centres: the wall's face is half a cell nearer
            wall_distance=lookup(grids.distance, map_index, at) - grids.resolution / 2,
            wall_normal=lookup(normal, map_index, at),
        )  # fmt: skip

    return euler_walk(position, velocity, speed, radius, map_index, bodies, dt, cfg=cfg,
                      grids=grids, lookup=lookup, accelerate=accelerate)  # fmt: skip
