"""Crowd models that keep bodies apart (gdrl.sim.people): ORCA's pieces in closed form, the way
round the pair, and scenes with known outcomes (a head-on meeting in a corridor, a person walking
at a standing pair, many random steps without overlap, the invisible robot)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

import gdrl
from gdrl.sim.people import (
    ORCAConfig,
    PairBodies,
    linear_program,
    nearest,
    orca_lines,
    time_to_collision,
    way_round,
)
from tests.conftest import write_ros_map

BODY_MODELS = ("hfv", "powerlaw", "orca")


# ----------------------------------------------------------------------------- closed forms
def test_time_to_collision_of_discs_closing_head_on():
    """Centres 4 m apart closing at 2 m/s, radii summing to 1 m: they touch after 1.5 s; moving
    apart, or passing 2 m aside, never (inf)."""
    offset = torch.tensor([[4.0, 0.0], [4.0, 0.0], [4.0, 2.0]])  # x_i - x_j
    relative = torch.tensor([[-2.0, 0.0], [2.0, 0.0], [-2.0, 0.0]])  # v_i - v_j
    tau = time_to_collision(offset, relative, torch.ones(3))[0]
    assert tau[0].item() == pytest.approx(1.5, abs=1e-5)
    assert math.isinf(tau[1].item()) and math.isinf(tau[2].item())


def test_the_linear_program_projects_on_a_line_and_a_corner_and_caps_the_speed():
    """The valid side of a line is left of its direction. Preferred (1, 0) against x <= 0.5 (the
    line through (0.5, 0) pointing +y) gives (0.5, 0); adding y >= 0.2 gives the corner
    (0.5, 0.2) when preferred (1, -1); preferred (3, 0), no line, max speed 1 gives (1, 0); a
    line the speed circle cannot reach keeps the velocity found before it."""
    point = torch.tensor([[[0.5, 0.0], [0.0, 0.2], [5.0, 0.0]]])
    direction = torch.tensor([[[0.0, 1.0], [1.0, 0.0], [0.0, 1.0]]])
    unit = torch.ones(1)

    def solve(active, preferred, max_speed=2.0):
        return linear_program(point, direction, torch.tensor([active]),
                              max_speed * unit, torch.tensor([preferred]))[0].tolist()  # fmt: skip

    assert solve([True, False, False], [1.0, 0.0]) == pytest.approx([0.5, 0.0])
    assert solve([True, True, False], [1.0, -1.0]) == pytest.approx([0.5, 0.2])
    assert solve([False, False, False], [3.0, 0.0], max_speed=1.0) == pytest.approx([1.0, 0.0])
    # x >= 5 is out of reach at 2 m/s: the first line's answer stands
    flipped = direction.clone()
    flipped[0, 2] = torch.tensor([0.0, -1.0])
    got = linear_program(point, flipped, torch.tensor([[True, False, True]]), 2 * unit,
                         torch.tensor([[1.0, 0.0]]))[0].tolist()  # fmt: skip
    assert got == pytest.approx([0.5, 0.0])


@pytest.mark.parametrize("aside", [0.0, 0.3, 0.8])
def test_an_orca_velocity_does_not_meet_a_standing_body_within_the_horizon(aside):
    """ORCA's guarantee: a person who takes all the avoiding (share 1) and keeps to the half-plane
    does not touch the body within the horizon. A person walking at 1.2 m/s at a standing disc
    3 m ahead (``aside`` m off the line), reach 0.8 m, horizon 5 s."""
    offset = torch.tensor([[3.0, aside]])  # the body minus the person
    velocity = torch.tensor([[1.2, 0.0]])
    point, direction = orca_lines(offset, velocity, torch.zeros(1, 2), torch.tensor([0.8]), 5.0,
                                  0.25, 1.0)  # fmt: skip
    new = linear_program(point.unsqueeze(1), direction.unsqueeze(1), torch.ones(1, 1, dtype=bool),
                         torch.tensor([1.56]), velocity)  # fmt: skip
    tau = time_to_collision(-offset, new, torch.tensor([0.8]))[0]
    assert tau.item() >= 5.0 - 1e-3
    assert new[0, 0].item() > 0.3  # it still walks on, round the body


def test_the_way_round_is_straight_when_clear_and_turns_at_a_body_ahead():
    """With nothing near, the goal's direction at the preferred speed; with a disc standing on
    the way, a heading whose ray misses it by the margin, walked no faster than preferred."""
    cfg = ORCAConfig()
    position, goal = torch.zeros(1, 1, 2), torch.tensor([[[8.0, 0.0]]])
    speed, radius = torch.tensor([[1.2]]), torch.tensor([[0.25]])
    far = (torch.tensor([[[0.0, 20.0]]]), torch.tensor([0.3]), torch.zeros(1, 1, 2))
    clear = way_round(position, goal, speed, radius, far, cfg)
    assert clear[0, 0].tolist() == pytest.approx([1.2, 0.0], abs=1e-5)
    ahead = (torch.tensor([[[3.0, 0.0]]]), torch.tensor([0.3]), torch.zeros(1, 1, 2))
    aside = way_round(position, goal, speed, radius, ahead, cfg)[0, 0]
    turn = math.degrees(math.atan2(aside[1].item(), aside[0].item()))
    assert 5.0 <= abs(turn) <= 75.0 and aside.norm().item() <= 1.2 + 1e-5
    # the line from the person along that heading passes the disc's centre farther than reach
    unit = aside / aside.norm()
    miss = abs(3.0 * unit[1].item())  # distance of (3, 0) from the ray
    assert miss >= 0.25 + 0.3 + cfg.body_margin - 0.05  # within one direction's 5 degrees


def test_the_way_round_of_two_people_head_on_turns_each_to_their_right():
    """Two people 6 m apart on one line walking at each other at 1.2 m/s: straight on, they meet;
    each takes the way nearest the goal's that misses the other, and of the two as good (left
    and right, by symmetry) the right one."""
    cfg = ORCAConfig()
    position = torch.tensor([[[0.0, 0.0], [6.0, 0.0]]])
    goal = torch.tensor([[[10.0, 0.0], [-4.0, 0.0]]])
    velocity = torch.tensor([[[1.2, 0.0], [-1.2, 0.0]]])
    speed, radius = torch.full((1, 2), 1.2), torch.full((1, 2), 0.25)
    way = way_round(position, goal, speed, radius, None, cfg, velocity)[0]
    assert way[0, 1].item() < -0.05 and way[1, 1].item() > 0.05  # right of +x, right of -x
    assert way[0, 0].item() > 0.5 and way[1, 0].item() < -0.5  # still on towards the goals
    alone = way_round(position, goal, speed, radius, None, cfg)[0]  # not seeing each other
    torch.testing.assert_close(alone, torch.tensor([[1.2, 0.0], [-1.2, 0.0]]))


def test_bad_orca_settings_name_the_key():
    for key, value in (("time_horizon", 0.0), ("directions", 0), ("field_of_view", 400.0),
                       ("body_margin", -0.1), ("reaction_time", -1.0)):  # fmt: skip
        with pytest.raises(ValueError, match=f"env.pedestrians.orca.{key}"):
            ORCAConfig(**{key: value}).validate()


# ------------------------------------------------------------------------------------ scenes
def _corridor(tmp_path, width=2.0, length=14.0):
    rows, cols = round(width / 0.1) + 2, round(length / 0.1)
    img = np.zeros((rows, cols), dtype=bool)
    img[[0, -1], :] = True
    img[:, [0, -1]] = True
    return write_ros_map(tmp_path, img, resolution=0.1, name="corridor")


def _room(tmp_path, pillar=True):
    img = np.zeros((80, 120), dtype=bool)  # 12 m x 8 m at 0.1 m, a pillar in the middle
    img[[0, -1], :] = True
    img[:, [0, -1]] = True
    if pillar:
        img[30:50, 55:65] = True
    return write_ros_map(tmp_path, img, resolution=0.1, name="room")


def _env(map_file, worlds, count, model, **pedestrians):
    env = gdrl.GuideDogEnv(batch_size=[worlds], pool_size=1, scenario="map", map_file=map_file,
                           pedestrians={"count": count, "model": model, **pedestrians},
                           lidar={"compile": False})  # fmt: skip
    env.reset()
    return env


def _place(env, position, goal, speed=1.2, radius=0.25):
    crowd = env.crowd
    crowd.position = (
        torch.as_tensor(position, dtype=torch.float32).expand_as(crowd.position).clone()
    )
    crowd.goal = torch.as_tensor(goal, dtype=torch.float32).expand_as(crowd.goal).clone()
    crowd.velocity = torch.zeros_like(crowd.velocity)
    crowd.speed = torch.full_like(crowd.speed, speed)
    crowd.radius = torch.full_like(crowd.radius, radius)
    crowd.walked = torch.zeros_like(crowd.walked)


def _park(env, x, y, heading=0.0):
    """The pair standing at (x, y), the follower straight behind."""
    state = torch.tensor([[x, y, heading, heading]]).expand_as(env._state).clone()
    env._state = state
    return state


def _walk(env, state, steps):
    """Steps the crowd alone round the pair at ``state``; the smallest gaps over the steps:
    between people, and from people to the robot, the cane and the follower (negative: overlap)."""
    map_index = env.pool.map_index[env._episode]
    people, pair = math.inf, math.inf
    for _ in range(steps):
        env.crowd.step(env.dt, map_index, PairBodies.between(env.pair, state, state, env.dt),
                       env.rng)  # fmt: skip
        c = env.crowd
        apart = (c.position.unsqueeze(2) - c.position.unsqueeze(1)).norm(dim=-1)
        apart = apart - c.radius.unsqueeze(2) - c.radius.unsqueeze(1)
        n = apart.shape[1]
        apart = apart + torch.eye(n) * 1e9
        people = min(people, apart.min().item())
        bodies = PairBodies.between(env.pair, state, state, env.dt)
        pair = min(pair, nearest(bodies, c.position, c.radius)[0].min().item())
    return people, pair


@pytest.mark.parametrize("offset", [0.0, 0.05, 0.2])
def test_two_people_meeting_head_on_in_a_2m_corridor_pass_without_contact(tmp_path, offset):
    """ORCA people walking at each other along a 2 m corridor (centres ``offset`` m off the same
    line) pass, each on their right, and reach the far end; their discs never touch."""
    env = _env(_corridor(tmp_path), 1, 2, "orca", react_to_robot=False)
    _place(env, [[[2.0, 1.1], [12.0, 1.1 + offset]]], [[[12.0, 1.1], [2.0, 1.1]]], speed=1.2)
    env.crowd.cfg.goal_radius = 0.01  # no new goals on the way
    people, closest, below = math.inf, math.inf, None
    for _ in range(16):  # 8 s
        people = min(people, _walk(env, env._state, 1)[0])
        p = env.crowd.position[0]
        if (p[0, 0] - p[1, 0]).abs().item() < closest:  # the step they are nearest side by side
            closest = (p[0, 0] - p[1, 0]).abs().item()
            below = (p[0, 1] < p[1, 1]).item()
    assert people > 0.0
    x = env.crowd.position[0, :, 0]
    assert x[0].item() > 11.0 and x[1].item() < 3.0  # they passed each other, to the far ends
    assert below  # each on their right: the one walking +x below the other as they pass


def test_two_people_meeting_exactly_head_on_in_the_open_each_step_to_their_right(tmp_path):
    """In the open, two people on one line walking at each other pass without contact, each on
    their right: the one walking +x below the other."""
    env = _env(_room(tmp_path, pillar=False), 1, 2, "orca", react_to_robot=False)
    _place(env, [[[2.0, 4.0], [10.0, 4.0]]], [[[10.0, 4.0], [2.0, 4.0]]], speed=1.2)
    env.crowd.cfg.goal_radius = 0.01
    lowest = math.inf
    for _ in range(14):  # 7 s
        people, _ = _walk(env, env._state, 1)
        p = env.crowd.position[0]
        lowest = min(lowest, people)
        if (p[0, 0] - p[1, 0]).abs().item() < 0.3:
            assert (p[0, 1] < p[1, 1]).item()
    assert lowest > 0.0
    x = env.crowd.position[0, :, 0]
    assert x[0].item() > 9.0 and x[1].item() < 3.0


@pytest.mark.parametrize(("aim", "aside"), [("robot", 0.0), ("cane", 0.1), ("follower", 0.3)])
def test_a_person_walking_at_a_standing_pair_walks_round_it(tmp_path, aim, aside):
    """A pair stands across the room's lower half; a person walks from 4 m away straight at its
    robot, its cane or its follower and on past it: they walk round with >= 0.2 m clearance."""
    env = _env(_room(tmp_path, pillar=False), 1, 1, "orca")
    state = _park(env, 4.0, 5.0, heading=math.pi / 2)  # facing +y, the follower 1.5 m below
    follower = env.pair.follower_pose(state)[0, :2]
    target = {"robot": state[0, :2], "cane": (state[0, :2] + follower) / 2, "follower": follower}
    y = target[aim][1].item() + aside
    _place(env, [[[0.5, y]]], [[[11.0, y]]])
    env.crowd.cfg.goal_radius = 0.01
    _, pair = _walk(env, state, 14)  # 7 s
    assert pair >= 0.2
    assert env.crowd.position[0, 0, 0].item() > 6.0  # it got past


def test_react_to_robot_false_is_crowdnavs_invisible_robot(tmp_path):
    """Without ``react_to_robot`` a person walks the straight line through a standing pair, as
    CrowdNav's humans walk through an invisible robot; with it, round."""
    gaps = {}
    for react in (False, True):
        env = _env(_room(tmp_path, pillar=False), 1, 1, "orca", react_to_robot=react)
        state = _park(env, 4.0, 5.0, heading=math.pi / 2)
        _place(env, [[[0.5, 4.25]]], [[[11.0, 4.25]]])  # at the cane's middle
        env.crowd.cfg.goal_radius = 0.01
        _, gaps[react] = _walk(env, state, 10)
        if not react:
            assert env.crowd.position[0, 0, 1].item() == pytest.approx(4.25, abs=1e-4)
    assert gaps[False] < 0 and gaps[True] >= 0.2


@pytest.mark.parametrize("model", ["hfv", "powerlaw", "orca"])
def test_no_two_bodies_overlap_in_10000_random_steps(tmp_path, model):
    """8 people a world walking among each other, a pillar and a standing pair, 64 worlds x 160
    steps: no two people's discs, and no person and the pair's bodies, overlap by more than
    1 cm; and the people do walk: a mean speed over 0.4 m/s of preferred speeds averaging
    0.95 m/s (``benchmarks/crowd_models.py`` measures 0.49 for orca, 0.54 for hfv in this room).
    """
    env = _env(_room(tmp_path), 64, 8, model)
    state = env._state.clone()
    map_index = env.pool.map_index[env._episode]
    bodies = PairBodies.between(env.pair, state, state, env.dt)
    people = pair = math.inf
    walked = 0.0
    for _ in range(160):
        before = env.crowd.position
        env.crowd.step(env.dt, map_index, bodies, env.rng)
        c = env.crowd
        walked += (c.position - before).norm(dim=-1).mean().item()
        apart = (c.position.unsqueeze(2) - c.position.unsqueeze(1)).norm(dim=-1)
        apart = apart - c.radius.unsqueeze(2) - c.radius.unsqueeze(1) + torch.eye(8) * 1e9
        people = min(people, apart.min().item())
        pair = min(pair, nearest(bodies, c.position, c.radius)[0].min().item())
    assert people > -0.01 and pair > -0.01
    assert walked / (160 * env.dt) > 0.4


@pytest.mark.parametrize("react", [True, False])
def test_the_orca_kernel_walks_as_the_tensor_code(tmp_path, react):
    """numba's ORCA walk (``gdrl.sim.kernels.orca``) against the tensor reference, one env step
    from the same state of 64 worlds of 8 people round a moving pair (or none)."""
    import functools

    from gdrl.envs.crowd import _lookup
    from gdrl.sim import kernels
    from gdrl.sim.people import orca_integrate

    if not kernels.available("cpu"):
        pytest.skip("numba is not available")
    env = _env(_room(tmp_path), 64, 8, "orca", react_to_robot=react)
    crowd, grids = env.crowd, env.pool.grids
    state = env._state.clone()
    map_index = env.pool.map_index[env._episode]
    moved = state.clone()  # the pair moving at 0.3 m/s along its heading, the follower after it
    moved[:, 0] += 0.15 * torch.cos(state[:, 2])
    moved[:, 1] += 0.15 * torch.sin(state[:, 2])
    bodies = PairBodies.between(env.pair, state, moved, env.dt) if react else None
    for _ in range(6):  # under way, some close to each other and the pair
        crowd.step(env.dt, map_index, bodies, env.rng)
    args = (crowd.position, crowd.velocity, crowd.goal, crowd.speed, crowd.radius, map_index,
            bodies, env.dt)  # fmt: skip
    want = orca_integrate(*args, cfg=crowd.cfg, grids=grids, normal=crowd.normal,
                          lookup=functools.partial(_lookup, grids))  # fmt: skip
    got = kernels.orca_walk(*args, cfg=crowd.cfg, grids=grids, normal=crowd.normal)
    for w, g in zip(want, got, strict=True):
        torch.testing.assert_close(g, w, atol=1e-4, rtol=0)
    assert (want[1].norm(dim=-1) > 0.3).float().mean() > 0.5  # most of them walk


# ------------------------------------------------------------------------------------ suites
def _suite(name, worlds=16):
    from tests.conftest import composed

    cfg = composed(f"env/crowd={name}", config_name="evaluate")
    env = gdrl.make_env(cfg.env, batch_size=[worlds], pool_size=worlds, lidar={"compile": False})
    env.reset()
    from gdrl.envs.layouts import _inside

    start, goal = env._state[:, :2], env.pool.goal[env._episode]
    bounds = ((0.0, 0.0), (20.0, 20.0))  # the suites' 20 x 20 m map
    return (
        env,
        start,
        goal,
        _inside((start + goal) / 2, env.crowd.cfg.layout, env.crowd.cfg, bounds),
    )


def test_a_layout_lies_round_the_middle_of_the_route_moved_in_from_the_walls():
    """The circle (4 m, 0.5 m of noise per axis, people of 0.3 m) fits a 20 x 20 m map round
    middles from 5.007 m to 14.993 m: one at (1, 10) moves to (5.007, 10), (10, 10) stays."""
    from gdrl.envs.layouts import _inside
    from gdrl.sim.crowd import PedestrianConfig

    cfg = PedestrianConfig(count=5, layout="circle", radius=(0.3, 0.3))
    got = _inside(torch.tensor([[1.0, 10.0], [10.0, 10.0]]), "circle", cfg, ((0, 0), (20, 20)))
    reach = 4.0 + 0.5 * math.sqrt(2) + 0.3
    torch.testing.assert_close(got, torch.tensor([[reach, 10.0], [10.0, 10.0]]))
    tight = _inside(torch.tensor([[1.0, 1.0]]), "circle", cfg, ((0, 0), (8, 8)))
    assert tight.tolist() == [[4.0, 4.0]]  # no room: the map's middle


def test_circle_crossing_puts_people_on_a_circle_round_the_route_walking_across():
    """CrowdNav's circle crossing: 5 ORCA people a world, each within 0.5 m (per axis) of the
    4 m circle round the middle of the pair's route (moved in from the walls), heading for the
    point opposite, clear of the pair by 1 m and of each other by 0.1 m."""
    env, _, _, middle = _suite("circle_crossing")
    crowd = env.crowd
    assert crowd.position.shape[1] == 5 and crowd.cfg.model == "orca"
    radius = (crowd.position - middle[:, None]).norm(dim=-1)
    assert ((radius - 4.0).abs() <= 0.5 * math.sqrt(2) + 1e-4).all()
    torch.testing.assert_close(
        crowd.position + crowd.goal, 2 * middle[:, None].expand_as(crowd.goal)
    )
    bodies = PairBodies.between(env.pair, env._state, env._state, env.dt)
    gap = nearest(bodies, crowd.position, crowd.radius)[0]  # robot, cane, follower
    assert (gap[..., [0, 2]] >= 1.0 - 1e-4).all() and (gap[..., 1] >= 0.7).all()
    apart = torch.cdist(crowd.position, crowd.position) - 0.6 + torch.eye(5) * 1e9
    assert (apart >= 0.1 - 1e-4).all()
    assert (crowd.speed == 1.0).all() and (crowd.radius == 0.3).all()


def test_square_crossing_sends_people_across_the_route_and_back():
    """CrowdNav's square crossing: 10 people a world start on one side of the route's line and
    head for the other, within the 10 m square round its middle, their goals apart and clear
    of the pair's goal; on arrival they head back to where they started."""
    env, start, goal, middle = _suite("square_crossing")
    crowd = env.crowd
    along = (goal - start) / (goal - start).norm(dim=-1, keepdim=True)

    def side(points):  # the signed distance from the route's line through its middle
        offset = points - middle[:, None]
        return along[:, None, 0] * offset[..., 1] - along[:, None, 1] * offset[..., 0]

    assert (side(crowd.position) * side(crowd.goal) <= 0).all()
    for points in (crowd.position, crowd.goal):
        offset = points - middle[:, None]
        ahead = (offset * along[:, None]).sum(-1)
        assert (ahead.abs() <= 5.0 + 1e-4).all() and (side(points).abs() <= 5.0 + 1e-4).all()
    apart = torch.cdist(crowd.goal, crowd.goal) - 0.6 + torch.eye(10) * 1e9
    assert (apart >= 0.1 - 1e-4).all()
    assert ((crowd.goal - goal[:, None]).norm(dim=-1) >= 1.3).all()
    starts, goals = crowd.position.clone(), crowd.goal.clone()
    map_index = env.pool.map_index[env._episode]
    turned = torch.zeros_like(crowd.speed, dtype=torch.bool)
    for _ in range(40):  # 20 s: at 1 m/s across at most 14 m, most arrive and turn back
        crowd.step(env.dt, map_index, None, env.rng)
        back = (crowd.goal - starts).norm(dim=-1) < 1e-5
        assert (back | ((crowd.goal - goals).norm(dim=-1) < 1e-5)).all()  # to and fro only
        turned |= back
    assert turned.float().mean() > 0.8
