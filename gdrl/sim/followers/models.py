"""Follower models: where the person is, given how the robot moved (``env.follower.model``).

Every model shares the env's pair state ``(x1, y1, theta1, theta2)``: the robot's pose and the
heading of the *rigid* cane, integrated by :func:`gdrl.sim.kinematics.step` as for the paper's
trailer. The rigid follower stands where that cane puts it (:meth:`FollowerModel.reference`);
the other models move a person of their own and report the follower pose
``(x, y, heading)`` of that person, the heading pointing from the person to the hitch, as the
rigid cane's does. The collisions, the sensing and the rewards read that pose.

* ``rigid``: the paper's cane (eq. 1).
* ``compliant``: the person a mass ``m`` on a spring-damper around the rigid follower position
  ``r(t)``, stiffness ``k_a`` along the cane and ``k_t`` across it, damping ratio ``zeta`` on
  each: ``e'' = -(k / m) e - 2 zeta sqrt(k / m) e'`` per axis, ``e = p - r``. With ``r`` moving
  linearly through a step and the axes at their mid-step direction this has no forcing, and a
  step is its exact solution, ``exp(A dt)``.
* ``leash``: a tether of at most ``L`` (``robot.cane_length``). While slack the person walks
  towards the hitch at ``walking_speed`` until ``L - slack`` from it; where the hitch pulls it
  past ``L`` the person is drawn along the tether onto the circle of radius ``L`` (a taut leash
  moves the person as a trailer: the tractrix, in the limit of small substeps).
* ``walker``: the person follows the rigid follower position with a first-order reaction lag
  ``tau``: ``q' = (r - q) / tau``, exact for ``r`` moving linearly through a step (the lag of a
  steady walk at speed ``v`` is ``v tau``), capped at ``top_speed``; the body sways sideways by
  ``A sin(2 pi f t + phase)``, the phase drawn per episode.

All are batched over worlds, device-agnostic and free of host syncs.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from gdrl.sim import kinematics
from gdrl.sim.followers.config import FollowerConfig

__all__ = ["CompliantFollower", "FollowerModel", "LeashFollower", "WalkerFollower"]


def _unit(v: Tensor) -> Tensor:
    return v / v.norm(dim=-1, keepdim=True).clamp_min(1e-9)


def _perp(v: Tensor) -> Tensor:
    return torch.stack((-v[..., 1], v[..., 0]), dim=-1)


class FollowerModel:
    """The rigid cane, and the interface of every model (module docstring)."""

    name = "rigid"

    def __init__(self, cfg: FollowerConfig, robot, batch: int, device) -> None:
        self.cfg, self.robot, self.device = cfg, robot, torch.device(device)
        self.position: Tensor | None = None  # (B, 2) [m]: the person, where a model moves one
        self._seen: list = []  # (state, its hitch and rigid follower position), the last two

    @property
    def rigid(self) -> bool:
        """Whether the person is where the cane puts them (the env then skips the model)."""
        return self.name == "rigid"

    def reference(self, state: Tensor) -> Tensor:
        """``(B, 2)``: where the rigid cane of pair states ``state`` puts the follower."""
        return self._points(state)[1]

    def hitch(self, state: Tensor) -> Tensor:
        """``(B, 2)``: the cane's attachment point on the robot."""
        return self._points(state)[0]

    def _points(self, state: Tensor) -> tuple[Tensor, Tensor]:
        """The hitch and the rigid follower position of ``state``, kept for the last two states
        (a step reads the one before and the one after; the env replaces, never edits, them)."""
        for seen, points in self._seen:
            if seen is state:
                return points
        r = self.robot
        hitch = kinematics.hitch_position(state, hitch_offset=r.hitch)
        cane = torch.stack((torch.cos(state[..., 3]), torch.sin(state[..., 3])), dim=-1)
        points = (hitch, hitch - r.cane_length * cane)
        self._seen = [(state, points), *self._seen[:1]]
        return points

    def reset(self, mask: Tensor, state: Tensor, speed: Tensor, rng) -> None:
        """Worlds ``mask`` start with the person at the rigid position of straight ``state``,
        walking with the robot at ``speed`` ``(B,)``."""

    def step(self, before: Tensor, after: Tensor, dt: float, rng) -> None:
        """The person's move while the pair state went from ``before`` to ``after``."""

    def pose(self, state: Tensor) -> Tensor:
        """``(B, 3)`` the follower pose ``(x, y, heading to the hitch)``."""
        if self.position is None:
            return torch.cat((self.reference(state), state[:, 3:4]), dim=-1)
        to_hitch = self.hitch(state) - self.position
        heading = torch.atan2(to_hitch[:, 1], to_hitch[:, 0])
        return torch.cat((self.position, heading.unsqueeze(-1)), dim=-1)

    def token(self) -> tuple:
        """Tensors whose identities change whenever the person moves (for memoised views)."""
        return (self.position,)


class _Moving(FollowerModel):
    """A model with a person of its own: a position per world."""

    def __init__(self, cfg, robot, batch, device) -> None:
        super().__init__(cfg, robot, batch, device)
        self.position = torch.zeros(batch, 2, device=self.device)

    def reset(self, mask, state, speed, rng) -> None:
        self.position = torch.where(mask.unsqueeze(-1), self.reference(state), self.position)


class CompliantFollower(_Moving):
    name = "compliant"

    def __init__(self, cfg, robot, batch, device) -> None:
        super().__init__(cfg, robot, batch, device)
        self.velocity = torch.zeros(batch, 2, device=self.device)
        self._transitions: dict[float, Tensor] = {}  # exp(A dt) per dt

    def reset(self, mask, state, speed, rng) -> None:
        super().reset(mask, state, speed, rng)  # walking with the robot along its heading
        heading = torch.stack((torch.cos(state[:, 2]), torch.sin(state[:, 2])), dim=-1)
        walking = speed.unsqueeze(-1) * heading
        self.velocity = torch.where(mask.unsqueeze(-1), walking, self.velocity)

    def step(self, before, after, dt, rng) -> None:
        r0, r1 = self.reference(before), self.reference(after)
        v_ref = (r1 - r0) / dt
        # the cane's axes through the step: along it (to the hitch) and across it, at mid-step
        along = _unit(_unit(self.hitch(before) - r0) + _unit(self.hitch(after) - r1))
        axes = torch.stack((along, _perp(along)), dim=1)  # (B, 2 axes, 2)
        e = torch.einsum("bij,bj->bi", axes, self.position - r0)  # (B, 2) off the reference
        de = torch.einsum("bij,bj->bi", axes, self.velocity - v_ref)
        m = self._transition(dt)  # (2 axes, 2, 2): exp(A dt) of each axis's oscillator
        e, de = m[:, 0, 0] * e + m[:, 0, 1] * de, m[:, 1, 0] * e + m[:, 1, 1] * de
        self.position = r1 + torch.einsum("bi,bij->bj", e, axes)
        self.velocity = v_ref + torch.einsum("bi,bij->bj", de, axes)

    def _transition(self, dt: float) -> Tensor:
        """The exact step of ``e'' = -w^2 e - 2 zeta w e'`` over ``dt`` for each axis: the error
        to a reference moving linearly through the step obeys it with no forcing."""
        if dt not in self._transitions:
            c = self.cfg.compliant
            w2 = torch.tensor(c.stiffness, dtype=torch.float64) / c.mass  # (2,) [1/s^2]
            a = torch.zeros(2, 2, 2, dtype=torch.float64)
            a[:, 0, 1] = 1.0
            a[:, 1, 0] = -w2
            a[:, 1, 1] = -2 * c.damping_ratio * w2.sqrt()
            self._transitions[dt] = torch.linalg.matrix_exp(a * dt).float().to(self.device)
        return self._transitions[dt]


class LeashFollower(_Moving):
    name = "leash"

    def step(self, before, after, dt, rng) -> None:
        leash, length = self.cfg.leash, self.robot.cane_length
        rest, n = length - leash.slack, int(self.cfg.substeps)
        h0, h1 = self.hitch(before), self.hitch(after)
        p, walk = self.position, leash.walking_speed * dt / n
        for i in range(n):  # substeps of all worlds at once; the hitch moves linearly
            hitch = h0 + (h1 - h0) * ((i + 1) / n)
            gap = hitch - p
            dist = gap.norm(dim=-1, keepdim=True).clamp_min(1e-9)
            walked = (dist - rest).clamp(0.0, walk)  # walks up while farther than rest
            pulled = (dist - walked - length).clamp_min(0.0)  # then a taut leash pulls it in
            p = p + gap * ((walked + pulled) / dist)  # both along the leash
        self.position = p


class WalkerFollower(_Moving):
    name = "walker"

    def __init__(self, cfg, robot, batch, device) -> None:
        super().__init__(cfg, robot, batch, device)
        self.lagged = torch.zeros(batch, 2, device=self.device)  # the person without the sway
        self.clock = torch.zeros(batch, device=self.device)  # [s] since the episode began
        self.phase = torch.zeros(batch, device=self.device)

    def reset(self, mask, state, speed, rng) -> None:
        super().reset(mask, state, speed, rng)
        keep = mask.unsqueeze(-1)
        self.lagged = torch.where(keep, self.reference(state), self.lagged)
        self.clock = torch.where(mask, 0.0, self.clock)
        drawn = 2 * math.pi * torch.rand(mask.shape, generator=rng, device=self.device)
        self.phase = torch.where(mask, drawn, self.phase)
        self.position = self._swayed(state, self.lagged)

    def step(self, before, after, dt, rng) -> None:
        w, tau = self.cfg.walker, self.cfg.walker.reaction_lag
        r0, r1 = self.reference(before), self.reference(after)
        v = (r1 - r0) / dt
        # exact first-order lag behind a reference moving linearly through the step
        q = r1 - v * tau + (self.lagged - r0 + v * tau) * math.exp(-dt / tau)
        move = q - self.lagged
        scale = (w.top_speed * dt / move.norm(dim=-1, keepdim=True).clamp_min(1e-9)).clamp(max=1)
        self.lagged = self.lagged + move * scale
        self.clock = self.clock + dt
        self.position = self._swayed(after, self.lagged)

    def _swayed(self, state: Tensor, lagged: Tensor) -> Tensor:
        w = self.cfg.walker
        side = _perp(_unit(self.hitch(state) - lagged))
        sway = w.sway_amplitude * torch.sin(
            2 * math.pi * w.sway_frequency * self.clock + self.phase
        )
        return lagged + sway.unsqueeze(-1) * side
