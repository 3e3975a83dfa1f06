"""Turning as the paper's differential drive turns: rate turns, their acceleration limit, the
hitch-angle (jackknife) limit, and the fixed-radius arcs kept as an action set."""

from __future__ import annotations

import math

import pytest
import torch

import gdrl
from gdrl.evaluation import EpisodeResult, summarize
from gdrl.sim import kinematics as K
from tests.conftest import room_image, write_ros_map

L = 1.5  # [m] cane


def run(state, v, omega, dt, n, *, h):
    for _ in range(n):
        state = K.step(state, v, omega, dt, cane_length=L, hitch_offset=h)
    return state


def test_turning_on_the_spot_leaves_the_follower_still():
    """v = 0 with the cane at the robot's centre (eq. 1): only the robot turns, the hitch angle
    grows as omega t."""
    state = torch.tensor([1.0, 2.0, 0.0, 0.0], dtype=torch.float64)
    follower = K.follower_position(state, cane_length=L, hitch_offset=0.0)
    out = run(state, 0.0, 0.6, 0.5, 4, h=0.0)
    assert float(out[2]) == pytest.approx(1.2)
    assert float(K.hitch_angle(out)) == pytest.approx(1.2)
    assert torch.allclose(K.follower_position(out, cane_length=L, hitch_offset=0.0), follower)


@pytest.mark.parametrize("h", [0.0, 0.35])
def test_constant_rate_converges_to_the_steady_circle(h):
    """phi' = 0 at v sin phi - h w cos phi = w L: phi* = atan2(h w, v) + asin(w L / |(v, h w)|)."""
    v, w = 0.36, 0.12
    out = run(torch.tensor([0.0, 0.0, 0.0, 0.0], dtype=torch.float64), v, w, 0.5, 400, h=h)
    norm = math.hypot(v, h * w)
    expected = math.atan2(h * w, v) + math.asin(w * L / norm)
    assert float(K.hitch_angle(out)) == pytest.approx(expected, abs=1e-6)


def test_without_a_steady_circle_phi_passes_the_limit_when_the_closed_form_says():
    """h = 0, w L / v > 1: phi' = a - b sin(phi) > 0 always. The time to reach phi_max is
    F(phi_max) - F(0) with F(phi) = 2 / k * atan((a tan(phi / 2) - b) / k), k = sqrt(a^2 - b^2)."""
    v, w, phi_max, dt = 0.12, 0.6, 1.35, 0.01
    a, b = w, v / L
    k = math.sqrt(a * a - b * b)

    def antiderivative(phi):
        return 2 / k * math.atan((a * math.tan(phi / 2) - b) / k)

    expected = antiderivative(phi_max) - antiderivative(0.0)
    state = torch.tensor([0.0, 0.0, 0.0, 0.0], dtype=torch.float64)
    steps = 0
    while float(K.hitch_angle(state)) <= phi_max:  # a known answer, one scalar world
        state = run(state, v, w, dt, 1, h=0.0)
        steps += 1
    assert steps * dt == pytest.approx(expected, abs=dt)


def on_the_spot_env(tmp_path, **kwargs):
    """An open room (16 x 12 m), the robot in its middle, the cane at its centre, standing still
    at speed level 0."""
    path = write_ros_map(tmp_path, room_image(), resolution=0.1)
    settings = dict(
        batch_size=[1],
        scenario="map",
        map_file=path,
        start=[8.0, 6.0, 0.0],
        goal=[12.0, 6.0],
        robot={"hitch_offset": 0.0},
        actions={"target_speeds": [0.0, 0.12, 0.24, 0.36]},
        lidar={"compile": False},
        cane_sensor={"noise_std": 0.0},
    )
    settings.update(kwargs)
    return gdrl.GuideDogEnv(**settings)


def test_the_env_turns_on_the_spot_and_reports_the_jackknife(tmp_path):
    """LEFT at speed 0: 0.3 rad per 0.5 s step; the hitch angle passes 1.35 rad on step 5, which
    ends the episode under reward=paper as a follower-safety event."""
    env = on_the_spot_env(tmp_path)
    td = env.reset()
    start_follower = td["follower_pose"][0, :2].clone()
    for step in range(1, 6):
        td = env.step(td.set("action", torch.tensor([0])))["next"]
        assert float(td["hitch_angle"]) == pytest.approx(0.3 * step, abs=1e-5)
        assert torch.allclose(td["follower_pose"][0, :2], start_follower, atol=1e-5)
        assert bool(td["collision", "jackknife"]) == (step == 5)
        assert bool(td["terminated"]) == (step == 5) and not bool(td["success"])
    assert float(td["reward_terms", "jackknife"]) == 1.0


def test_turn_rate_is_rate_limited_by_the_angular_acceleration(tmp_path):
    env = on_the_spot_env(tmp_path, robot={"hitch_offset": 0.0, "max_angular_accel": 0.4})
    td = env.reset()
    rates = []
    for action in (0, 0, 0, 0, 1):  # LEFT x 4, then IDLE
        td = env.step(td.set("action", torch.tensor([action])))["next"]
        rates.append(float(td["turn_rate"]))
    assert rates == pytest.approx([0.2, 0.4, 0.6, 0.6, 0.4])  # 0.4 rad/s^2 * 0.5 s a step


def test_robot_only_records_the_jackknife_but_goes_on(tmp_path):
    robot_only = {
        "weights": {"jackknife": 0.0},
        "terminate_on_jackknife": False,
        "terminate_on_follower_collision": False,
    }
    env = on_the_spot_env(tmp_path, reward=robot_only)
    td = env.reset()
    for _ in range(6):
        td = env.step(td.set("action", torch.tensor([0])))["next"]
        assert not bool(td["terminated"])
    assert bool(td["collision", "jackknife"]) and float(td["reward_terms", "jackknife"]) == 1.0


def test_arc_action_set_drives_fixed_radius_arcs_exactly():
    """env/actions=arc: omega = turn * v / turn_radius with the speed rate limited, as the
    kinematics integrate it, bit for bit."""
    env = gdrl.GuideDogEnv(
        batch_size=[2], pool_size=2, actions={"turn_model": "arc"}, lidar={"compile": False}
    )
    td = env.reset()
    state = torch.cat((td["robot_pose"], td["follower_pose"][:, 2:]), dim=-1)
    speed = td["speed"][:, 0].clone()
    level = torch.zeros(2, dtype=torch.long)
    speeds = torch.tensor([0.12, 0.24, 0.36])
    for action in (3, 0, 0, 3, 2, 2, 1, 4, 0):  # FASTER, LEFT, ..., SLOWER, LEFT
        change = {3: 1, 4: -1}.get(action, 0)
        level = (level + change).clamp(0, 2)
        speed = speed + (speeds[level] - speed).clamp(-0.25, 0.25)  # max_accel * dt
        turn = {0: 1.0, 2: -1.0}.get(action, 0.0)
        omega = turn * speed / 2.0
        state = K.step(state, speed, omega, 0.5, cane_length=1.5, hitch_offset=0.35, substeps=4)
        td = env.step(td.set("action", torch.full((2,), action)))["next"]
        assert torch.equal(td["robot_pose"], state[:, :3])
        assert torch.equal(td["turn_rate"][:, 0], omega)


def test_jackknife_counts_in_the_evaluation_and_hurts_safe_success():
    def episode(i, **flags):
        base = dict(steps=10, episode_return=0.0, robot_collision=False, timeout=False)
        base.update(success=True, follower_collision=False)
        return EpisodeResult(episode=i, **{**base, **flags})

    results = [episode(0), episode(1, jackknife=True), episode(2, success=False, jackknife=True)]
    summary = summarize(results)
    assert summary["jackknife_rate"] == pytest.approx(2 / 3)
    assert summary["success_rate"] == pytest.approx(2 / 3)
    assert summary["safe_success_rate"] == pytest.approx(1 / 3)
    assert results[1].outcome == "goal, jackknifed" and results[2].outcome == "jackknife"


def test_arc_and_rate_settings_are_checked():
    with pytest.raises(ValueError, match="target_speeds"):  # an arc needs speed to turn
        gdrl.GuideDogEnv(
            batch_size=[1],
            pool_size=1,
            actions={"turn_model": "arc", "target_speeds": [0.0, 0.36]},
        )
    with pytest.raises(ValueError, match="max_turn_rate"):
        gdrl.GuideDogEnv(batch_size=[1], pool_size=1, robot={"max_turn_rate": 0.3})


def test_arcs_that_would_jackknife_or_not_be_arcs_are_refused():
    from gdrl.sim.robot import RobotConfig

    robot = RobotConfig()
    # a held 2 m arc settles at the closed-form steady hitch angle, under the limit
    v = 0.36
    out = run(torch.tensor([0.0, 0.0, 0.0, 0.0], dtype=torch.float64), v, v / 2.0, 0.5, 400, h=0.35)
    assert float(K.hitch_angle(out)) == pytest.approx(robot.steady_hitch_angle(2.0), abs=1e-6)
    assert robot.steady_hitch_angle(2.0) < robot.max_hitch_angle < robot.steady_hitch_angle(1.55)
    with pytest.raises(ValueError, match="a held turn would jackknife"):
        gdrl.GuideDogEnv(
            batch_size=[1], pool_size=1, actions={"turn_model": "arc", "turn_radius": 1.55}
        )
    with pytest.raises(ValueError, match="the arcs would not be arcs"):
        gdrl.GuideDogEnv(
            batch_size=[1],
            pool_size=1,
            actions={"turn_model": "arc"},
            robot={"max_angular_accel": 0.5},
        )


def spin_hitch_angle(t: float, omega: float, h: float) -> float:
    """The hitch angle after spinning on the spot at ``omega`` for ``t`` seconds from straight:
    ``phi' = omega (1 + e cos phi)``, ``e = h / L``, integrates to
    ``omega t = 2 / sqrt(1 - e^2) atan(sqrt((1 - e) / (1 + e)) tan(phi / 2))``."""
    e = h / L
    half = math.atan(math.tan(omega * t * math.sqrt(1 - e * e) / 2) / math.sqrt((1 - e) / (1 + e)))
    return 2 * half


@pytest.mark.parametrize("turn_at_rest", [True, False])
def test_a_guide_can_stop_and_a_stopped_guide_holds_still(turn_at_rest):
    """``env/actions=stop``: SLOWER from 0.12 m/s stops the pair at once; held LEFT at rest
    spins the robot on the spot (the hitch angle as in closed form, a jackknife in 2 s) unless
    ``turn_at_rest`` is off, when the pair stands as it stood."""
    from tests.conftest import composed

    actions = dict(composed("env/actions=stop").env.actions, turn_at_rest=turn_at_rest)
    env = gdrl.GuideDogEnv(
        batch_size=[1], pool_size=1, actions=actions, lidar={"compile": False},
        reward={"terminate_on_jackknife": False},
    )  # fmt: skip
    td = env.reset()
    td["action"] = torch.tensor([4])  # SLOWER
    td = env.step(td)["next"]
    assert float(td["speed"]) == 0.0 and float(td["hitch_angle"]) == 0.0
    standing = td["robot_pose"].clone()
    for k in range(1, 5):
        td["action"] = torch.tensor([0])  # LEFT
        td = env.step(td)["next"]
        assert torch.equal(td["robot_pose"][:, :2], standing[:, :2])  # on the spot
        want = spin_hitch_angle(0.5 * k, 0.6, 0.35) if turn_at_rest else 0.0
        assert float(td["hitch_angle"]) == pytest.approx(want, abs=2e-4), k
    assert bool(td["collision", "jackknife"]) == turn_at_rest  # 1.39 rad at 2 s
    if not turn_at_rest:
        assert torch.equal(td["robot_pose"], standing)
