"""Tractor-trailer kinematics of the guide robot and its follower (paper §2.2).

The robot (tractor) is a unicycle; the follower (trailer) holds a rigid cane of length
``cane_length`` attached at a hitch point ``hitch_offset`` metres behind the robot's reference
point. The state of one robot-follower pair is the tensor ``(x1, y1, theta1, theta2)``:

* ``(x1, y1)`` -- the robot's reference point (the centre of its footprint) [m],
* ``theta1``   -- the robot's heading [rad],
* ``theta2``   -- the cane's heading, i.e. the follower's heading [rad].

The hitch is at ``(x1, y1) - hitch_offset * (cos theta1, sin theta1)`` and the follower at
``hitch - cane_length * (cos theta2, sin theta2)``, so the follower is exactly ``cane_length``
from the hitch by construction (with ``hitch_offset = 0`` this is the paper's eq. 1).

Dynamics (pure rolling, no slip of the follower across the cane)::

    x1'     = v cos theta1
    y1'     = v sin theta1
    theta1' = omega
    theta2' = (v sin phi - hitch_offset * omega * cos phi) / cane_length,   phi = theta1 - theta2

With ``hitch_offset = 0`` the last line is the paper's eq. 2 written for the hitch angle,
``phi' = omega - (v / L) sin phi`` (the paper labels that angle ``theta2``).

Every function is batched over any leading shape and runs on any device; none syncs with the host.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from gdrl.sim import kernels

__all__ = [
    "follower_position",
    "hitch_angle",
    "hitch_angle_rate",
    "hitch_position",
    "steady_turn_follower_radius",
    "step",
    "wrap_angle",
]


def wrap_angle(angle: Tensor) -> Tensor:
    """Wraps angles to ``(-pi, pi]``."""
    wrapped = torch.remainder(angle + math.pi, 2 * math.pi) - math.pi
    # remainder maps an odd multiple of pi to -pi; the half-open interval wants +pi.
    return torch.where(wrapped <= -math.pi, wrapped + 2 * math.pi, wrapped)


def hitch_angle(state: Tensor) -> Tensor:
    """The hitch angle ``phi = theta1 - theta2`` wrapped to ``(-pi, pi]``, shape ``(...)``."""
    return wrap_angle(state[..., 2] - state[..., 3])


def hitch_position(state: Tensor, *, hitch_offset: float) -> Tensor:
    """The cane's attachment point on the robot, shape ``(..., 2)`` [m]."""
    theta1 = state[..., 2]
    heading = torch.stack((torch.cos(theta1), torch.sin(theta1)), dim=-1)
    return state[..., :2] - hitch_offset * heading


def follower_position(state: Tensor, *, cane_length: float, hitch_offset: float) -> Tensor:
    """The follower's position, shape ``(..., 2)`` [m] (eq. 1 when ``hitch_offset = 0``)."""
    theta2 = state[..., 3]
    cane = torch.stack((torch.cos(theta2), torch.sin(theta2)), dim=-1)
    return hitch_position(state, hitch_offset=hitch_offset) - cane_length * cane


def hitch_angle_rate(
    phi: Tensor, v: Tensor, omega: Tensor, *, cane_length: float, hitch_offset: float
) -> Tensor:
    """``phi' = omega - (v sin phi - hitch_offset * omega * cos phi) / cane_length``."""
    return omega - (v * torch.sin(phi) - hitch_offset * omega * torch.cos(phi)) / cane_length


def steady_turn_follower_radius(radius: float, *, cane_length: float, hitch_offset: float) -> float:
    """Radius of the circle the follower converges to while the robot turns on ``radius`` [m].

    The hitch runs on a circle of radius ``sqrt(R^2 + hitch_offset^2)``; the cane is tangent to the
    follower's circle, so ``R_f = sqrt(R^2 + hitch_offset^2 - cane_length^2)``. There is no steady
    state (the pair jackknifes) when that is imaginary.
    """
    squared = radius**2 + hitch_offset**2 - cane_length**2
    if squared < 0:
        raise ValueError(
            f"a turn of radius {radius} m has no steady state for cane_length={cane_length} m and "
            f"hitch_offset={hitch_offset} m: the radius must be at least "
            f"{math.sqrt(cane_length**2 - hitch_offset**2):.3f} m"
        )
    return math.sqrt(squared)


def step(
    state: Tensor,
    v: Tensor | float,
    omega: Tensor | float,
    dt: float,
    *,
    cane_length: float,
    hitch_offset: float,
    substeps: int = 4,
    backend: str = "torch",
) -> Tensor:
    """Advances the pair by ``dt`` seconds at constant speed ``v`` [m/s] and turn rate ``omega`` [rad/s].

    The robot's unicycle motion is integrated exactly (an arc, or a line when ``omega = 0``).
    Over a step ``theta1(t) = theta1 + omega t`` is known, so the follower reduces to the autonomous
    scalar ODE of the hitch angle, integrated with ``substeps`` RK4 steps (local error
    ``O((dt / substeps)^5)``; over 10^4 steps of 0.5 s the follower drifts by well under a millimetre,
    see the tests).

    Args:
        state: ``(..., 4)`` tensor ``(x1, y1, theta1, theta2)``.
        v, omega: speed and turn rate, broadcast against ``state[..., 0]``.
        dt: step length [s].
        backend: as :func:`gdrl.sim.lidar.cast_rays`; with ``auto`` or ``kernel``, float32
            states ``(B, 4)`` on the CPU step in numba's twin of this code
            (:func:`gdrl.sim.kernels.pair_step`), unless a gradient is wanted; the rest here.
            The env and its planners' model pass the env's backend, so both take the same path.

    Returns:
        The new state, ``(..., 4)``; both headings wrapped to ``(-pi, pi]``.
    """
    if cane_length <= 0:
        raise ValueError(f"cane_length must be > 0, got {cane_length}")
    if substeps < 1 or int(substeps) != substeps:
        raise ValueError(f"substeps must be an integer >= 1, got {substeps}")
    if _in_kernel(state, v, omega, backend):
        return kernels.pair_step(
            state, v, omega, dt, cane_length=cane_length, hitch_offset=hitch_offset,
            substeps=substeps,
        )  # fmt: skip
    x, y, theta1 = state[..., 0], state[..., 1], state[..., 2]
    v = torch.as_tensor(v, dtype=state.dtype, device=state.device).expand_as(x)
    omega = torch.as_tensor(omega, dtype=state.dtype, device=state.device).expand_as(x)

    # Exact unicycle arc. sin(a + b) - sin(a) = 2 cos(a + b/2) sin(b/2) keeps it well conditioned
    # for small omega; sinc(b/2) * b/2 = sin(b/2), so the straight line is the omega -> 0 limit.
    half_turn = 0.5 * omega * dt
    chord = v * dt * torch.sinc(half_turn / math.pi)  # sinc is sin(pi x) / (pi x)
    mid_heading = theta1 + half_turn
    new_x = x + chord * torch.cos(mid_heading)
    new_y = y + chord * torch.sin(mid_heading)
    new_theta1 = theta1 + omega * dt

    phi = state[..., 2] - state[..., 3]
    h = dt / substeps

    def rate(p: Tensor) -> Tensor:
        return hitch_angle_rate(p, v, omega, cane_length=cane_length, hitch_offset=hitch_offset)

    for _ in range(substeps):  # a few RK4 stages over all worlds at once, not a loop over worlds
        k1 = rate(phi)
        k2 = rate(phi + 0.5 * h * k1)
        k3 = rate(phi + 0.5 * h * k2)
        k4 = rate(phi + h * k3)
        phi = phi + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    new_theta2 = new_theta1 - phi
    return torch.stack((new_x, new_y, wrap_angle(new_theta1), wrap_angle(new_theta2)), dim=-1)


def _in_kernel(state: Tensor, v, omega, backend: str) -> bool:
    """Whether :func:`step` runs in :func:`gdrl.sim.kernels.pair_step` for ``state``."""
    if backend == "torch" or state.dim() != 2 or state.dtype != torch.float32:
        return False
    wanted = any(isinstance(t, Tensor) and t.requires_grad for t in (state, v, omega))
    return not wanted and kernels.on_cpu(backend, state.device)
