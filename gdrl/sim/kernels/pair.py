"""The pair's step, one world at a time, written once: :func:`gdrl.sim.kinematics.step`.

The robot's exact unicycle arc, then the hitch angle's ODE by RK4 substeps, with the same float32
operations in the same order as the tensor reference, so the two agree to the last bit or two of
float32. The tensor reference is hundreds of small tensor ops (16 evaluations of the hitch-angle
rate at 4 substeps); one world's step here is a few hundred instructions.
"""

from __future__ import annotations

import math

from numba import float32
from numba.extending import register_jitable

PI = float32(math.pi)
TWO_PI = float32(2 * math.pi)


@register_jitable
def wrap(angle):
    """``angle`` wrapped to ``(-pi, pi]``, as :func:`gdrl.sim.kinematics.wrap_angle` (torch's
    ``remainder`` and Python's ``%`` are both ``fmod`` moved to the divisor's sign)."""
    wrapped = (angle + PI) % TWO_PI - PI
    return wrapped + TWO_PI if wrapped <= -PI else wrapped


@register_jitable
def hitch_rate(phi, v, omega, hitch, cane):
    """``phi' = omega - (v sin phi - hitch * omega * cos phi) / cane``."""
    return omega - (v * float32(math.sin(phi)) - hitch * omega * float32(math.cos(phi))) / cane


@register_jitable
def pair_step(b, state, v, omega, constants, substeps, out):
    """World ``b``'s state ``(x, y, theta1, theta2)`` after one step into ``out[b]``;
    ``constants`` = ``(dt, cane, hitch, dt / 2, dt / substeps / 2, dt / substeps, dt / substeps
    / 6)`` in float32, each rounded once as the reference's Python scalars are."""
    dt, cane, hitch, half_dt, half_h, h, sixth_h = constants
    x, y, theta1 = state[b, 0], state[b, 1], state[b, 2]
    speed, turn = v[b], omega[b]
    half_turn = half_dt * turn
    scaled = half_turn / PI  # torch.sinc(x) is sin(pi x) / (pi x), 1 at 0
    if scaled == 0:
        sinc = float32(1.0)
    else:
        angle = scaled * PI
        sinc = float32(math.sin(angle)) / angle
    chord = speed * dt * sinc
    mid = theta1 + half_turn
    out[b, 0] = x + chord * float32(math.cos(mid))
    out[b, 1] = y + chord * float32(math.sin(mid))
    new_theta1 = theta1 + turn * dt
    phi = state[b, 2] - state[b, 3]
    for _ in range(substeps):
        k1 = hitch_rate(phi, speed, turn, hitch, cane)
        k2 = hitch_rate(phi + half_h * k1, speed, turn, hitch, cane)
        k3 = hitch_rate(phi + half_h * k2, speed, turn, hitch, cane)
        k4 = hitch_rate(phi + h * k3, speed, turn, hitch, cane)
        phi = phi + sixth_h * (k1 + float32(2.0) * k2 + float32(2.0) * k3 + k4)
    out[b, 2] = wrap(new_theta1)
    out[b, 3] = wrap(new_theta1 - phi)
