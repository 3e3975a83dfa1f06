"""Anticipatory people (``env.pedestrians.model=powerlaw``): Karamouzas, Skinner and Guy's
time-to-collision power law, with Helbing, Farkas and Vicsek's forces under contact, batched.

I. Karamouzas, B. Skinner and S. J. Guy, "Universal power law governing pedestrian
interactions", Phys. Rev. Lett. 113, 238701 (2014), measured an interaction energy between two
people that depends only on their time to collision ``tau`` (their discs' first touch if both
kept their velocities): ``E(tau) = k / tau^2 exp(-tau / tau0)``, ``k = 1.5 m^2/s^2``,
``tau0 = 3 s``. Its force, ``-grad E``, turns a person aside seconds before a collision, not a
few centimetres before it as a distance force does: people walk round a standing robot and pass
each other in a corridor. With relative position ``p = x_i - x_j``, velocity ``u = v_i - v_j``,
radii summed ``R``, ``a = u.u``, ``b = p.u``, ``c = p.p - R^2``, ``D = b^2 - a c``:
``tau = (-b - sqrt(D)) / a`` (when ``D > 0``, ``b < 0``) and

    F = k exp(-tau / tau0) tau^-2 (2 / tau + 1 / tau0) * -(u + (b u - a p) / sqrt(D)) / a

Under contact (``tau = 0``), HFV's body force and sliding friction push and slide bodies apart
(:func:`gdrl.sim.people.hfv.contact_force` without its distance term), walls repel as in
Helbing and Molnár's model, and a move that would deepen an overlap is not made
(:func:`gdrl.sim.people.walk.deepens_overlap`).

The guide pair counts as three bodies: the robot's rectangle (two discs that cover it), the cane
(points 0.25 m apart, closer than any person is wide) and the follower's disc. Each body turns a
person by its disc with the smallest time to collision, so a long cane weighs as one body.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import torch
from torch import Tensor

from gdrl.sim.people.bodies import PairBodies, nearest
from gdrl.sim.people.hfv import EXPONENT_FLOOR, HFVConfig, contact_force
from gdrl.sim.people.walk import euler_walk

__all__ = [
    "PowerLawConfig",
    "pair_discs",
    "powerlaw_accelerations",
    "powerlaw_integrate",
    "time_to_collision",
]

CANE_SPACING = 0.25  # [m] between the cane's points: a 0.5 m wide person cannot pass between


@dataclass
class PowerLawConfig:
    """``env.pedestrians.powerlaw``: the constants of Karamouzas, Skinner & Guy (2014)."""

    scale: float = 1.5  # [m^2/s^2] k, the energy's scale per unit mass
    horizon: float = 3.0  # [s] tau0, beyond which interactions fade
    max_accel: float = 20.0  # [m/s^2] the avoidance force's cap (their simulations cap it)

    def validate(self, prefix: str = "env.pedestrians.powerlaw") -> None:
        for name in ("scale", "horizon", "max_accel"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{prefix}.{name} must be > 0, got {getattr(self, name)}")


def time_to_collision(offset: Tensor, relative: Tensor, reach: Tensor) -> tuple[Tensor, ...]:
    """``tau`` [s] ``(...)`` until discs at ``offset`` ``(..., 2)`` (``x_i - x_j``) moving at
    ``relative`` ``(..., 2)`` (``v_i - v_j``) with radii summing to ``reach`` touch, ``inf`` if
    they never do or already touch; and ``a``, ``b``, ``sqrt(D)`` for the force."""
    a = relative.square().sum(-1)
    b = (offset * relative).sum(-1)
    c = offset.square().sum(-1) - reach.square()
    d = b.square() - a * c
    root = d.clamp_min(0).sqrt()
    tau = (-b - root) / a.clamp_min(1e-12)
    meets = (d > 0) & (b < 0) & (c > 0) & (a > 1e-12)
    return torch.where(meets, tau, math.inf), a, b, root


def avoidance(offset: Tensor, relative: Tensor, reach: Tensor, cfg: PowerLawConfig):
    """The power law's force per unit mass ``(..., 2)`` on ``i`` from ``j``, and ``tau``."""
    tau, a, b, root = time_to_collision(offset, relative, reach)
    finite = torch.isfinite(tau)
    t = torch.where(finite, tau, 1.0).clamp_min(1e-3)
    magnitude = cfg.scale * torch.exp(-t / cfg.horizon) / t.square() * (2 / t + 1 / cfg.horizon)
    gradient = -(relative + (b.unsqueeze(-1) * relative - a.unsqueeze(-1) * offset)
                 / root.clamp_min(1e-9).unsqueeze(-1)) / a.clamp_min(1e-12).unsqueeze(-1)  # fmt: skip
    force = torch.where(finite.unsqueeze(-1), magnitude.unsqueeze(-1) * gradient, 0.0)
    return force, tau


def pair_discs(bodies: PairBodies) -> tuple[Tensor, Tensor, Tensor, list[slice]]:
    """The pair as discs: centres ``(B, M, 2)``, radii ``(M,)``, velocities ``(B, M, 2)`` and
    each body's slice of them (robot, cane, follower)."""
    half_length, half_width = bodies.half
    pose = bodies.pose
    heading = torch.stack((torch.cos(pose[:, 2]), torch.sin(pose[:, 2])), dim=-1)
    quarter = (half_length / 2) * heading
    robot = torch.stack((pose[:, :2] + quarter, pose[:, :2] - quarter), dim=1)
    cover = math.hypot(half_length / 2, half_width)  # each disc covers half the rectangle
    count = max(2, math.ceil(bodies.cane_length / CANE_SPACING) + 1)
    along = torch.linspace(0, 1, count, device=pose.device)[:-1]  # the last is the follower's
    axis = (bodies.follower - bodies.hitch).unsqueeze(1)
    cane = bodies.hitch.unsqueeze(1) + along.view(1, -1, 1) * axis
    cane_v = bodies.velocity.unsqueeze(1) + along.view(1, -1, 1) * (
        bodies.follower_velocity - bodies.velocity
    ).unsqueeze(1)
    centres = torch.cat((robot, cane, bodies.follower.unsqueeze(1)), dim=1)
    radii = torch.tensor(
        [cover] * 2 + [0.0] * len(along) + [bodies.follower_radius], device=pose.device
    )
    velocity = torch.cat(
        (bodies.velocity.unsqueeze(1).expand(-1, 2, -1), cane_v, bodies.follower_velocity[:, None]),
        dim=1,
    )
    groups = [slice(0, 2), slice(2, 2 + len(along)), slice(2 + len(along), 3 + len(along))]
    return centres, radii, velocity, groups


def powerlaw_accelerations(
    position: Tensor,
    velocity: Tensor,
    goal: Tensor,
    speed: Tensor,
    radius: Tensor,
    *,
    relaxation_time: float,
    cfg: PowerLawConfig,
    contact: HFVConfig,
    bodies: PairBodies | None,
    walls: Tensor,
) -> Tensor:
    """The acceleration ``(B, N, 2)`` [m/s^2] of each person (arguments as
    :func:`gdrl.sim.people.hfv.hfv_accelerations`; ``walls`` the walls' acceleration
    ``(B, N, 2)``, as the Helbing-Molnár model gives it)."""
    to_goal = goal - position
    direction = to_goal / to_goal.norm(dim=-1, keepdim=True).clamp_min(1e-6)
    accel = (speed.unsqueeze(-1) * direction - velocity) / relaxation_time + walls
    offset = position.unsqueeze(2) - position.unsqueeze(1)  # (B, N, N, 2), i minus j
    relative = velocity.unsqueeze(2) - velocity.unsqueeze(1)
    reach = radius.unsqueeze(2) + radius.unsqueeze(1)
    force, _ = avoidance(offset, relative, reach, cfg)
    distance = offset.norm(dim=-1)
    normal = offset / distance.unsqueeze(-1).clamp_min(1e-9)
    force = force + contact_force(normal, reach - distance, -relative, _touch_only(contact))
    n = position.shape[1]
    self_pair = torch.eye(n, dtype=torch.bool, device=position.device).unsqueeze(-1)
    steer = force.masked_fill(self_pair, 0.0).sum(dim=2)
    if bodies is not None:
        steer = steer + _from_bodies(position, velocity, radius, bodies, cfg, contact)
    return accel + _cap(steer, cfg.max_accel)


def _from_bodies(position, velocity, radius, bodies, cfg, contact) -> Tensor:
    """``(B, N, 2)``: the pair's bodies' push, each body by its most imminent disc."""
    centres, radii, body_velocity, groups = pair_discs(bodies)
    offset = position.unsqueeze(2) - centres.unsqueeze(1)  # (B, N, M, 2)
    relative = velocity.unsqueeze(2) - body_velocity.unsqueeze(1)
    reach = radius.unsqueeze(-1) + radii
    force, tau = avoidance(offset, relative, reach, cfg)
    total = torch.zeros_like(position)
    for group in groups:  # the robot, the cane, the follower
        first = tau[..., group].argmin(dim=-1, keepdim=True)  # (B, N, 1)
        total = (
            total
            + force[..., group, :].gather(2, first.unsqueeze(-1).expand(-1, -1, 1, 2))[:, :, 0]
        )
    gap, normal, at = nearest(bodies, position, radius)
    touch = contact_force(normal, -gap, at - velocity.unsqueeze(2), _touch_only(contact))
    return total + touch.sum(dim=2)


def _touch_only(contact: HFVConfig) -> HFVConfig:
    """HFV's constants without the distance term: the power law does the avoiding."""
    return replace(contact, repulsion=0.0)


def _cap(force: Tensor, limit: float) -> Tensor:
    """``force`` ``(..., 2)`` scaled down to at most ``limit`` in norm."""
    norm = force.norm(dim=-1, keepdim=True)
    return force * (limit / norm.clamp_min(1e-9)).clamp(max=1.0)


def wall_push(distance: Tensor, normal: Tensor, cfg) -> Tensor:
    """Helbing and Molnár's walls, ``U0 / R exp(-d / R)`` along ``normal`` ``(B, N, 2)`` at rim
    distances ``distance`` ``(B, N)`` (``cfg`` a :class:`~gdrl.sim.crowd.PedestrianConfig`)."""
    decay = (distance.clamp_min(0) / cfg.wall_range).clamp_max(-EXPONENT_FLOOR)
    return (cfg.wall_repulsion / cfg.wall_range * torch.exp(-decay)).unsqueeze(-1) * normal


def powerlaw_integrate(
    position, velocity, goal, speed, radius, map_index, bodies, dt, *, cfg, grids, lookup,
    normal,
):  # fmt: skip
    """The power-law walk for all worlds (arguments as
    :func:`gdrl.sim.people.hfv.hfv_integrate`): the new ``(position, velocity)``."""

    def accelerate(at, moving):
        distance = lookup(grids.distance, map_index, at) - radius
        walls = wall_push(distance, lookup(normal, map_index, at), cfg)
        return powerlaw_accelerations(
            at, moving, goal, speed, radius,
            relaxation_time=cfg.relaxation_time, cfg=cfg.powerlaw, contact=cfg.hfv,
            bodies=bodies, walls=walls,
        )  # fmt: skip

    return euler_walk(position, velocity, speed, radius, map_index, bodies, dt, cfg=cfg,
                      grids=grids, lookup=lookup, accelerate=accelerate)  # fmt: skip
