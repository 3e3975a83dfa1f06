"""Known answers for the tractor-trailer kinematics (paper §2.2)."""

from __future__ import annotations

import math

import pytest
import torch
from scipy.integrate import solve_ivp

from gdrl.sim import kinematics as K

L, H = 1.5, 0.35


def run(state, v, omega, dt, n, **kw):
    for _ in range(n):
        state = K.step(
            state,
            v,
            omega,
            dt,
            cane_length=kw.get("L", L),
            hitch_offset=kw.get("h", H),
            substeps=kw.get("substeps", 4),
        )
    return state


def test_wrap_angle_half_open_interval():
    angles = torch.tensor(
        [math.pi, -math.pi, 3 * math.pi, -3 * math.pi, 0.5, 2 * math.pi + 0.5], dtype=torch.float64
    )
    wrapped = K.wrap_angle(angles)
    assert wrapped.tolist() == pytest.approx([math.pi, math.pi, math.pi, math.pi, 0.5, 0.5])
    assert (wrapped > -math.pi).all() and (wrapped <= math.pi).all()


def test_follower_straight_behind_at_cane_length_plus_hitch():
    state = torch.tensor([[2.0, 3.0, 0.0, 0.0], [0.0, 0.0, math.pi / 2, math.pi / 2]])
    f = K.follower_position(state, cane_length=L, hitch_offset=H)
    assert f[0].tolist() == pytest.approx([2.0 - H - L, 3.0])
    assert f[1].tolist() == pytest.approx([0.0, -H - L], abs=1e-6)


def test_hitch_offset_zero_is_paper_eq1():
    state = torch.tensor([1.0, 2.0, 0.3, -0.4])
    f = K.follower_position(state, cane_length=L, hitch_offset=0.0)
    assert f.tolist() == pytest.approx([1.0 - L * math.cos(-0.4), 2.0 - L * math.sin(-0.4)])


def test_straight_line_exact_and_phi_decays_as_closed_form():
    # omega = 0: phi' = -(v/L) sin(phi)  =>  tan(phi/2) = tan(phi0/2) exp(-v t / L), for any hitch.
    phi0, v, dt, n = 1.0, 0.36, 0.5, 40
    for h in (0.0, H):
        state = torch.tensor([0.0, 0.0, 0.0, -phi0], dtype=torch.float64)
        out = run(state, v, 0.0, dt, n, h=h)
        t = n * dt
        expected = 2 * math.atan(math.tan(phi0 / 2) * math.exp(-v * t / L))
        assert float(K.hitch_angle(out)) == pytest.approx(expected, abs=1e-7)
        assert out[:3].tolist() == pytest.approx([v * t, 0.0, 0.0], abs=1e-9)


def test_unicycle_arc_is_exact():
    v, omega, dt = 0.3, 0.2, 0.5
    state = torch.tensor([0.0, 0.0, 0.0, 0.0], dtype=torch.float64)
    out = run(state, v, omega, dt, 10)
    t, r = 10 * dt, v / omega
    assert out[0].item() == pytest.approx(r * math.sin(omega * t), abs=1e-12)
    assert out[1].item() == pytest.approx(r * (1 - math.cos(omega * t)), abs=1e-12)
    assert out[2].item() == pytest.approx(omega * t)


@pytest.mark.parametrize("h", [0.0, H, 0.6])
def test_constant_turn_converges_to_concentric_circles(h):
    radius, v = 2.5, 0.3
    omega = v / radius
    state = torch.tensor([0.0, 0.0, 0.0, 0.0], dtype=torch.float64)
    out = run(state, v, omega, 0.5, 1200, h=h)  # 600 s: many time constants L / v
    centre = torch.tensor(
        [0.0, radius], dtype=torch.float64
    )  # left turn from the origin heading +x
    f = K.follower_position(out, cane_length=L, hitch_offset=h)
    assert (out[:2] - centre).norm().item() == pytest.approx(radius, abs=1e-9)
    expected = K.steady_turn_follower_radius(radius, cane_length=L, hitch_offset=h)
    assert expected == pytest.approx(math.sqrt(radius**2 + h**2 - L**2))
    assert (f - centre).norm().item() == pytest.approx(expected, abs=1e-6)
    assert expected < radius or h > L  # the follower cuts inside the robot's circle


def test_hitch_offset_zero_matches_paper_hitch_angle_equation():
    # The paper's eq. 2 as an ODE of (x1, y1, theta1, phi) with phi' = omega - (v/L) sin(phi).
    v, omega = 0.3, -0.15

    def paper(_t, y):
        return [v * math.cos(y[2]), v * math.sin(y[2]), omega, omega - (v / L) * math.sin(y[3])]

    sol = solve_ivp(paper, (0, 20.0), [0.0, 0.0, 0.2, 0.5], rtol=1e-11, atol=1e-12)
    state = torch.tensor([0.0, 0.0, 0.2, 0.2 - 0.5], dtype=torch.float64)
    out = run(state, v, omega, 0.5, 40, h=0.0)
    x, y, _, phi = sol.y[:, -1]
    assert out[:2].tolist() == pytest.approx([x, y], abs=1e-9)
    assert float(K.hitch_angle(out)) == pytest.approx(
        float(K.wrap_angle(torch.tensor(phi))), abs=1e-7
    )


def test_follower_exactly_cane_length_from_hitch_and_no_drift_over_long_episodes():
    g = torch.Generator().manual_seed(0)
    # 16 independent random drives of 1000 steps (8 min each), batched.
    n_steps, dt = 1000, 0.5
    v = torch.rand(n_steps, 16, generator=g, dtype=torch.float64) * 0.36
    omega = (torch.rand(n_steps, 16, generator=g, dtype=torch.float64) - 0.5) * 0.36
    coarse = fine = torch.zeros(16, 4, dtype=torch.float64)
    for i in range(n_steps):
        coarse = K.step(coarse, v[i], omega[i], dt, cane_length=L, hitch_offset=H, substeps=4)
        fine = K.step(fine, v[i], omega[i], dt, cane_length=L, hitch_offset=H, substeps=32)
    f_coarse = K.follower_position(coarse, cane_length=L, hitch_offset=H)
    f_fine = K.follower_position(fine, cane_length=L, hitch_offset=H)
    hitch = K.hitch_position(coarse, hitch_offset=H)
    assert (f_coarse - hitch).norm(dim=-1).tolist() == pytest.approx([L] * 16, abs=1e-12)
    assert (f_coarse - f_fine).norm(dim=-1).max().item() < 1e-4  # [m] after 1000 steps


def test_batched_over_any_leading_shape_with_broadcast_controls():
    state = torch.zeros(2, 3, 4)
    v = torch.full((2, 3), 0.2)
    out = K.step(state, v, 0.1, 0.5, cane_length=L, hitch_offset=H)
    assert out.shape == (2, 3, 4)
    single = K.step(torch.zeros(4), 0.2, 0.1, 0.5, cane_length=L, hitch_offset=H)
    assert torch.allclose(out, single.expand(2, 3, 4))
    assert K.follower_position(out, cane_length=L, hitch_offset=H).shape == (2, 3, 2)
    assert K.hitch_angle(out).shape == (2, 3)


def test_bad_input():
    with pytest.raises(ValueError, match="cane_length"):
        K.step(torch.zeros(4), 0.1, 0.0, 0.5, cane_length=0.0, hitch_offset=H)
    with pytest.raises(ValueError, match="substeps"):
        K.step(torch.zeros(4), 0.1, 0.0, 0.5, cane_length=L, hitch_offset=H, substeps=0)
    with pytest.raises(ValueError, match="no steady state"):
        K.steady_turn_follower_radius(1.0, cane_length=L, hitch_offset=H)
