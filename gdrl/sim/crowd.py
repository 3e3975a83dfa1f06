"""Walking pedestrians, batched: Helbing and Molnár's social force model, and how sensors and
bodies meet them (ray-disc hits, disc contacts).

Every function takes ``(B, N, ...)`` tensors, ``B`` worlds of ``N`` pedestrians, and loops over
neither. The model (D. Helbing and P. Molnár, "Social force model for pedestrian dynamics",
Phys. Rev. E 51, 4282, 1995; the defaults of :class:`PedestrianConfig` are that paper's):

* the desired force ``(v0 e - v) / tau`` towards the pedestrian's goal at its preferred speed;
* the repulsion of every other pedestrian ``b`` (and, with ``react_to_robot``, of the robot and
  the follower), ``-grad V0 exp(-b / sigma)`` with the elliptic ``b`` of eq. (4),
  ``2 b = sqrt((|r| + |r - v_b dt e_b|)^2 - (v_b dt)^2)``, weighted by ``c`` outside the field
  of view ``2 phi``;
* the repulsion of walls, ``U0 / R exp(-d / R)`` along the gradient of the map's distance field.

``socialforce`` and ``pysocialforce`` (PyPI) implement the same model for one scene at a time, in
numpy loops over scenes; gdrl steps thousands of worlds at once on any device, so the model is
written here as tensor code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch
from torch import Tensor

from gdrl.sim.people.hfv import HFVConfig
from gdrl.sim.people.orca import ORCAConfig
from gdrl.sim.people.powerlaw import PowerLawConfig

__all__ = [
    "LAYOUTS",
    "PedestrianConfig",
    "box_clearance",
    "box_gaps",
    "disc_clearance",
    "ray_disc_ranges",
    "social_forces",
]


ROUTES = ("auto", "free", "path")
# where people start and head for: free (their routes), or CrowdNav's open-space scenarios
# (Chen et al., ICRA 2019) round the middle of the pair's route: circle (on a circle, to the
# point opposite) and square (from one side of the route to the other)
LAYOUTS = ("free", "circle", "square", "walkway")
# social_force: Helbing & Molnár (1995), the pair two moving points; hfv: Helbing, Farkas &
# Vicsek (2000), bodies with contact forces, the pair's rectangle, cane and disc as obstacles;
# powerlaw: Karamouzas, Skinner & Guy (2014), anticipating collisions, with HFV's contact;
# orca: van den Berg et al. (2011), velocities out of every body's velocity obstacle
MODELS = ("social_force", "hfv", "powerlaw", "orca")
# The wall force's exponent is clamped at -DECAY_FLOOR: e^-50 is 2e-22, so a clamped force is
# below 1e-20 m/s^2, and float32 stays out of subnormal numbers (from 17 m off a wall), which cost
# a CPU about a hundred cycles an operation: far pairs, before their cutoff
# (PedestrianConfig.repulsion_cutoff), made the crowd kernel 2x slower.
DECAY_FLOOR = 50.0


@dataclass
class PedestrianConfig:
    """``env.pedestrians``: how many walk in each world, and their model."""

    count: int = 0  # [pedestrians] per world; 0: a static world, as without this block
    speed: tuple[float, float] = (0.5, 1.4)  # [m/s] preferred speeds, drawn per pedestrian
    radius: tuple[float, float] = (0.25, 0.3)  # [m] body discs, drawn per pedestrian
    model: str = "social_force"  # one of MODELS
    react_to_robot: bool = True  # the robot and follower repel them (False: an invisible robot)
    relaxation_time: float = 0.5  # [s] tau (Helbing & Molnár 1995)
    repulsion: float = 2.1  # [m^2/s^2] V0 between pedestrians (ibid.)
    repulsion_range: float = 0.3  # [m] sigma (ibid.)
    step_time: float = 2.0  # [s] dt of the elliptic b: how far ahead b looks (ibid.)
    wall_repulsion: float = 10.0  # [m^2/s^2] U0 (ibid.)
    wall_range: float = 0.2  # [m] R (ibid.)
    field_of_view: float = 200.0  # [deg] 2 phi (ibid.)
    behind_weight: float = 0.5  # c: the weight of a force from outside the field of view (ibid.)
    max_speed_factor: float = 1.3  # speeds are capped at this times the preferred speed (ibid.)
    # [sigma] a pair's repulsion is zero where b >= this times sigma: at 12 (3.6 m) it would be
    # about V0 / sigma e^-12, 4e-5 to 5e-5 m/s^2, against a desired force of about 1 m/s^2. Most
    # pairs of a world lie beyond it, and the crowd kernel skips them.
    repulsion_cutoff: float = 12.0
    # [count] integration steps per env step: 0.25 s at dt = 0.5 s (pysocialforce steps 0.4 s)
    substeps: int = 2
    goal_radius: float = 0.5  # [m] a pedestrian draws a new goal within this of its goal
    # where they walk: free (goals anywhere free), path (to and fro along the map's route, a
    # corridor's centre line), auto (path in corridors, free elsewhere)
    routes: str = "auto"
    # [m] routes=path: people walk this far right of the route's centre line, as people keep
    # to one side of a corridor (to the right: Moussaïd et al., Proc. R. Soc. B 276, 2755, 2009)
    keep_right: float = 0.0
    # one of LAYOUTS; circle and square: people cross, back and forth; walkway: to and fro along
    # a passage's walkways (env.scenario=junction or doorway)
    layout: str = "free"
    circle_radius: float = 4.0  # [m] layout=circle (CrowdNav's circle_radius)
    square_width: float = 10.0  # [m] layout=square: the square's side (CrowdNav's square_width)
    hfv: HFVConfig = field(default_factory=HFVConfig)  # hfv, and powerlaw's contact forces
    powerlaw: PowerLawConfig = field(default_factory=PowerLawConfig)  # model=powerlaw
    orca: ORCAConfig = field(default_factory=ORCAConfig)  # model=orca

    def validate(self, prefix: str = "env.pedestrians") -> None:
        if self.count < 0:
            raise ValueError(f"{prefix}.count must be >= 0, got {self.count}")
        if self.model not in MODELS:
            raise ValueError(
                f"{prefix}.model: unknown model {self.model!r}; choose one of {MODELS}"
            )
        self.hfv.validate(f"{prefix}.hfv")
        self.powerlaw.validate(f"{prefix}.powerlaw")
        self.orca.validate(f"{prefix}.orca")
        for name, low in (("speed", 0.0), ("radius", 0.0)):
            a, b = getattr(self, name)
            if not low < a <= b:
                raise ValueError(
                    f"{prefix}.{name} must be [low, high] with 0 < low <= high, got {[a, b]}"
                )
        positive = ("relaxation_time", "repulsion_range", "step_time", "wall_range", "goal_radius")
        for name in (*positive, "repulsion_cutoff"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{prefix}.{name} must be > 0, got {getattr(self, name)}")
        if self.substeps < 1:
            raise ValueError(f"{prefix}.substeps must be >= 1, got {self.substeps}")
        if self.routes not in ROUTES:
            raise ValueError(f"{prefix}.routes: unknown {self.routes!r}; choose one of {ROUTES}")
        if self.layout not in LAYOUTS:
            raise ValueError(f"{prefix}.layout: unknown {self.layout!r}; choose one of {LAYOUTS}")
        for name in ("circle_radius", "square_width"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{prefix}.{name} must be > 0, got {getattr(self, name)}")


def social_forces(
    position: Tensor,
    velocity: Tensor,
    goal: Tensor,
    preferred_speed: Tensor,
    cfg: PedestrianConfig,
    *,
    others: tuple[Tensor, Tensor] | None = None,
    wall_distance: Tensor,
    wall_normal: Tensor,
) -> Tensor:
    """The acceleration ``(B, N, 2)`` [m/s^2] of each pedestrian.

    Args:
        position, velocity, goal: ``(B, N, 2)``; ``preferred_speed`` ``(B, N)``.
        others: agents that repel but do not move by the model (the robot and the follower),
            ``(positions, velocities)`` ``(B, M, 2)`` each.
        wall_distance: ``(B, N)`` [m] to the nearest obstacle; ``wall_normal`` ``(B, N, 2)`` the
            unit direction away from it.
    """
    to_goal = goal - position
    direction = to_goal / to_goal.norm(dim=-1, keepdim=True).clamp_min(1e-6)
    desired = (preferred_speed.unsqueeze(-1) * direction - velocity) / cfg.relaxation_time
    sources, source_velocity = position, velocity
    if others is not None:
        sources = torch.cat((position, others[0]), dim=1)
        source_velocity = torch.cat((velocity, others[1]), dim=1)
    repulsion = _pairwise_repulsion(position, direction, sources, source_velocity, cfg)
    decay = (wall_distance / cfg.wall_range).clamp_max(DECAY_FLOOR)
    walls = cfg.wall_repulsion / cfg.wall_range * torch.exp(-decay)
    return desired + repulsion + walls.unsqueeze(-1) * wall_normal


def _pairwise_repulsion(position, direction, sources, source_velocity, cfg) -> Tensor:
    """Sum over sources ``b`` of ``-grad_r V0 exp(-b(r) / sigma)``, ``r = r_a - r_b``, with the
    field-of-view weight; a pedestrian does not repel itself."""
    n = position.shape[1]
    r = position.unsqueeze(2) - sources.unsqueeze(1)  # (B, N, S, 2)
    speed = source_velocity.norm(dim=-1)  # (B, S)
    heading = source_velocity / speed.unsqueeze(-1).clamp_min(1e-6)
    s = (cfg.step_time * speed).unsqueeze(1).unsqueeze(-1) * heading.unsqueeze(1)  # v_b dt e_b
    q = r - s
    r_norm, q_norm = r.norm(dim=-1), q.norm(dim=-1)
    total = r_norm + q_norm
    b = 0.5 * (total.square() - s.square().sum(-1)).clamp_min(1e-12).sqrt()
    # grad_r b = (|r| + |q|) (r / |r| + q / |q|) / (4 b)
    unit_sum = r / r_norm.unsqueeze(-1).clamp_min(1e-6) + q / q_norm.unsqueeze(-1).clamp_min(1e-6)
    grad_b = total.unsqueeze(-1) * unit_sum / (4 * b.unsqueeze(-1).clamp_min(1e-6))
    decay = b / cfg.repulsion_range
    magnitude = cfg.repulsion / cfg.repulsion_range * torch.exp(-decay)
    magnitude = torch.where(decay < cfg.repulsion_cutoff, magnitude, 0.0)
    force = magnitude.unsqueeze(-1) * grad_b
    # a force from behind (outside the field of view) counts less: e . (-f) < |f| cos(phi)
    seen = (direction.unsqueeze(2) * -force).sum(-1) >= force.norm(dim=-1) * math.cos(
        math.radians(cfg.field_of_view / 2)
    )
    weight = torch.where(seen, 1.0, cfg.behind_weight)
    self_pair = torch.eye(n, sources.shape[1], dtype=torch.bool, device=position.device)
    weight = weight.masked_fill(self_pair, 0.0)
    return (weight.unsqueeze(-1) * force).sum(dim=2)


def ray_disc_ranges(
    origins: Tensor, angles: Tensor, centres: Tensor, radii: Tensor, max_range: float
) -> Tensor:
    """Distance ``(B, R)`` [m] along rays from ``origins`` ``(B, 2)`` at world ``angles``
    ``(B, R)`` to the first of the discs ``centres`` ``(B, N, 2)``, ``radii`` ``(B, N)``;
    ``max_range`` where a ray meets none ahead. An origin inside a disc gives 0."""
    direction = torch.stack((torch.cos(angles), torch.sin(angles)), dim=-1)  # (B, R, 2)
    offset = centres - origins.unsqueeze(1)  # (B, N, 2)
    along = torch.einsum("brk,bnk->brn", direction, offset)  # projection on the ray
    gap = offset.square().sum(-1).unsqueeze(1) - along.square()  # squared miss distance
    half_chord = (radii.square().unsqueeze(1) - gap).clamp_min(0).sqrt()
    entry = along - half_chord
    inside = offset.norm(dim=-1).unsqueeze(1) <= radii.unsqueeze(1)
    hit = (gap <= radii.square().unsqueeze(1)) & (along + half_chord >= 0)
    distance = torch.where(inside, 0.0, entry.clamp_min(0))
    distance = torch.where(hit | inside, distance, max_range)
    if distance.shape[-1] == 0:  # no discs: nothing in the way
        return torch.full(angles.shape, max_range, device=angles.device)
    return distance.amin(dim=-1).clamp(max=max_range)


def box_clearance(
    poses: Tensor, half_length: float, half_width: float, centres: Tensor, radii: Tensor
) -> Tensor:
    """``(B,)`` [m]: the exact gap from a ``2 half_length x 2 half_width`` rectangle centred at
    ``poses`` ``(B, 3)`` (long side along the heading) to the rim of the nearest disc
    ``centres`` ``(B, N, 2)``, ``radii`` ``(B, N)``: the rectangle's signed distance at the
    centre minus the radius, negative in contact; ``inf`` with no discs."""
    if centres.shape[1] == 0:
        return torch.full(poses.shape[:1], math.inf, device=poses.device)
    return box_gaps(poses, half_length, half_width, centres, radii).amin(dim=-1)


def box_gaps(
    poses: Tensor, half_length: float, half_width: float, centres: Tensor, radii: Tensor
) -> Tensor:
    """``(B, N)`` [m]: the gap from the rectangle of :func:`box_clearance` to each disc's rim."""
    cos, sin = torch.cos(poses[:, 2:3]), torch.sin(poses[:, 2:3])
    offset = centres - poses[:, None, :2]  # (B, N, 2)
    ahead = (cos * offset[..., 0] + sin * offset[..., 1]).abs() - half_length
    aside = (-sin * offset[..., 0] + cos * offset[..., 1]).abs() - half_width
    outside = torch.hypot(ahead.clamp_min(0), aside.clamp_min(0))
    inside = torch.maximum(ahead, aside).clamp_max(0)
    return outside + inside - radii


def disc_clearance(points: Tensor, centres: Tensor, radii: Tensor) -> Tensor:
    """``(B,)`` [m]: the smallest distance from a body's sample ``points`` ``(B, P, 2)`` to the
    rim of any disc ``(B, N)``; negative inside one (a contact), ``inf`` with no discs."""
    if centres.shape[1] == 0:
        return torch.full(points.shape[:1], math.inf, device=points.device)
    gap = torch.cdist(points, centres) - radii.unsqueeze(1)  # (B, P, N)
    return gap.flatten(1).amin(dim=-1)
