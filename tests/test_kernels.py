"""numba's fused kernels against the tensor reference they replace: the same ray hits, contacts,
frames and crowd steps on random maps and poses, and the backend switch."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from tensordict import TensorDict

import gdrl
from gdrl.envs.crowd import _integrate
from gdrl.sim import kernels
from gdrl.sim.crowd import box_clearance, disc_clearance, ray_disc_ranges
from gdrl.sim.grid import GridStack
from gdrl.sim.lidar import cast_rays
from gdrl.sim.raster import EgocentricRaster
from gdrl.sim.robot import GuidePair, RobotConfig
from tests.conftest import open_grid, stack

pytestmark = pytest.mark.skipif(not kernels.available("cpu"), reason="numba is not installed")


def random_maps(count: int, size: int, seed: int) -> np.ndarray:
    """Walled maps with random blocks of 1 to 7 cells."""
    rng = np.random.default_rng(seed)
    maps = []
    for _ in range(count):
        grid = open_grid(size, size)
        for _ in range(size // 3):
            r, c = rng.integers(1, size - 8, size=2)
            grid[r : r + rng.integers(1, 8), c : c + rng.integers(1, 8)] = True
        maps.append(grid)
    return np.stack(maps)


def random_rays(grids: GridStack, worlds: int, beams: int, seed: int):
    """Origins in free cells of random maps, and random world angles."""
    g = torch.Generator().manual_seed(seed)
    maps = grids.occupied.shape[0]
    map_index = torch.randint(maps, (worlds,), generator=g)
    free = [torch.nonzero(~grids.occupied[k]) for k in range(maps)]
    cells = torch.stack(
        [free[k][torch.randint(len(free[k]), (1,), generator=g)][0] for k in map_index.tolist()]
    )
    offset = torch.rand(worlds, 2, generator=g)
    origins = (cells.flip(-1) + offset) * grids.resolution
    angles = torch.rand(worlds, beams, generator=g) * 2 * math.pi - math.pi
    return map_index, origins, angles


def hit_cells(grids, map_index, origins, angles, ranges) -> torch.Tensor:
    """The flat cell just past each hit (where the ray stopped)."""
    direction = torch.stack((torch.cos(angles), torch.sin(angles)), dim=-1)
    past = origins.unsqueeze(1) + (ranges.unsqueeze(-1) + 1e-4) * direction
    index, inside = grids.flat_index(map_index, past)
    return torch.where(inside, index, -1)


@pytest.mark.parametrize("worlds", [3, 1001])  # the serial build; the parallel one, a partial chunk
def test_the_kernels_compactions_change_no_range(worlds):
    grids = stack(*random_maps(3, 90, 4), resolution=0.2)
    map_index, origins, angles = random_rays(grids, worlds, 63, 4)
    args = (grids, map_index, origins, angles, 10.0)
    for budget in (1, 5, 8, 9, 40):
        first = kernels.cast_rays(*args, max_iterations=budget, compact_every=1)
        for every in (3, 8, 40, 100):
            again = kernels.cast_rays(*args, max_iterations=budget, compact_every=every)
            assert torch.equal(again[0], first[0]) and torch.equal(again[1], first[1])
    for bad in (0, -1):
        with pytest.raises(ValueError, match="compact_every"):
            kernels.cast_rays(*args, max_iterations=40, compact_every=bad)


def test_rays_from_off_the_map_stop_at_once_in_the_kernel_as_in_the_reference():
    """The map's ring of obstacle cells stops them; far, infinite and NaN origins read no
    memory outside the field (the kernel clamps positions before it converts them)."""
    grids = stack(*random_maps(2, 60, 3))
    far = torch.tensor([[-50.0, -50.0], [1e6, 3.0], [5.0, 1e9], [3e9, -3e9]])
    odd = torch.tensor([[float("nan"), 2.0], [2.0, float("inf")], [-float("inf"), 1.0]])
    angles = torch.rand(7, 16, generator=torch.Generator().manual_seed(0)) * 2 * math.pi
    map_index = torch.tensor([0, 1, 0, 1, 0, 1, 0])
    ranges, done = cast_rays(
        grids, map_index, torch.cat((far, odd)), angles, 10.0, return_converged=True
    )
    assert torch.equal(ranges, torch.zeros(7, 16)) and done.all()
    reference, ref_done = cast_rays(
        grids, map_index[:4], far, angles[:4], 10.0, return_converged=True, backend="torch"
    )
    assert torch.equal(reference, ranges[:4]) and torch.equal(ref_done, done[:4])


@pytest.mark.parametrize("beams, resolution, seed", [(64, 0.2, 0), (37, 0.1, 1), (5, 0.25, 2)])
def test_the_march_hits_the_same_cells_within_1e_5_m(beams, resolution, seed):
    grids = stack(*random_maps(4, 90, seed), resolution=resolution)
    map_index, origins, angles = random_rays(grids, 300, beams, seed)
    # short budgets too: below, at and past the kernel's sweeps between compactions
    for max_range, iterations in (
        (10.0, 40),
        (4.0, 40),
        (30.0, 1),
        (30.0, 5),
        (30.0, 8),
        (30.0, 9),
    ):
        args = (grids, map_index, origins, angles, max_range)
        kernel, done = cast_rays(*args, max_iterations=iterations, return_converged=True)
        reference, ref_done = cast_rays(
            *args, max_iterations=iterations, return_converged=True, backend="torch"
        )
        assert (kernel - reference).abs().max() <= 1e-5
        assert torch.equal(done, ref_done)
        cells = hit_cells(grids, map_index, origins, angles, kernel)
        same = cells == hit_cells(grids, map_index, origins, angles, reference)
        assert same[done].all()
        if iterations == 40:
            assert done.float().mean() > 0.95


def test_a_one_world_scan_and_an_odd_beam_count():
    grids = stack(*random_maps(1, 60, 3))
    map_index, origins, angles = random_rays(grids, 1, 7, 3)
    kernel = cast_rays(grids, map_index, origins, angles, 10.0)
    assert torch.allclose(kernel, cast_rays(grids, map_index, origins, angles, 10.0, backend="torch"), atol=1e-5)  # fmt: skip


def test_pedestrian_discs_cut_the_rays_as_the_reference_does():
    grids = stack(*random_maps(2, 80, 4))
    map_index, origins, angles = random_rays(grids, 200, 32, 4)
    g = torch.Generator().manual_seed(4)
    centres = origins.unsqueeze(1) + torch.randn(200, 6, 2, generator=g) * 2.0
    radii = torch.rand(200, 6, generator=g) * 0.1 + 0.25
    discs = (centres, radii)
    kernel = cast_rays(grids, map_index, origins, angles, 10.0, discs=discs)
    walls = cast_rays(grids, map_index, origins, angles, 10.0, backend="torch")
    reference = torch.minimum(walls, ray_disc_ranges(origins, angles, centres, radii, 10.0))
    assert (kernel < walls - 1e-3).float().mean() > 0.05  # the discs are in the way of some rays
    # the ray-disc root sqrt(r^2 - gap) loses digits in float32 at grazing hits: 1e-4 m
    assert (kernel - reference).abs().max() <= 1e-4


@pytest.mark.parametrize("collide_cane", [False, True])
def test_body_contacts_match_on_random_poses(collide_cane):
    grids = stack(*random_maps(3, 80, 5))
    pair = GuidePair(RobotConfig(), spacing=grids.resolution / 2, collide_cane=collide_cane)
    g = torch.Generator().manual_seed(5)
    worlds = 2000
    state = torch.cat(
        (torch.rand(worlds, 2, generator=g) * 17 - 0.5, torch.rand(worlds, 2, generator=g) * 7),
        dim=1,
    )  # some poses half off the map
    map_index = torch.randint(3, (worlds,), generator=g)
    kernel = pair.contacts(grids, map_index, state)
    reference = pair.contacts(grids, map_index, state, backend="torch")
    assert kernel.keys() == reference.keys()
    for key in reference:
        assert torch.equal(kernel[key], reference[key]), key
    assert 0.1 < reference["robot"].float().mean() < 0.9  # both outcomes are covered
    assert (reference["follower_in_margin"] & ~reference["follower"]).any()
    for inflated in (False, True):  # collisions (the rollouts' question) take the same kernel
        fast = pair.collisions(grids, map_index, state, inflated=inflated)
        slow = pair.collisions(grids, map_index, state, inflated=inflated, backend="torch")
        for a, b, name in zip(fast, slow, ("robot", "follower"), strict=True):
            assert torch.equal(a, b), (name, inflated)
            key = f"{name}_in_margin" if inflated else name
            assert torch.equal(a, reference[key]), (name, inflated)


def test_frames_are_identical_with_pedestrians_at_the_border():
    g = torch.Generator().manual_seed(6)
    worlds = 64
    ranges = torch.rand(worlds, 64, generator=g) * 12  # some beyond the 10 m range
    follower = torch.randn(worlds, 2, generator=g)
    target = torch.randn(worlds, 2, generator=g) * 10  # many beyond the frame: drawn on its border
    pedestrians = (torch.rand(worlds, 8, 2, generator=g) - 0.5) * 14  # some half off the frame
    kw = dict(num_beams=64, max_range=10.0)
    kernel = EgocentricRaster(**kw, backend="kernel")
    reference = EgocentricRaster(**kw, backend="torch")
    for peds in (None, pedestrians):
        frames = kernel.render(ranges, follower, target, peds)
        assert torch.equal(frames, reference.render(ranges, follower, target, peds))
    values = set(frames.unique().tolist())
    assert values == {0, 64, 128, 192, 224, 255}


def test_a_pedestrian_half_off_the_frame_is_drawn_on_its_edge():
    raster = EgocentricRaster(num_beams=8, max_range=10.0, backend="torch")
    frame = raster.render(
        torch.full((1, 8), 10.0), torch.tensor([[-1.0, 0.0]]), torch.tensor([[3.0, 0.0]]),
        torch.tensor([[[6.4, 0.0]]]),  # its centre on the frame's top edge, 6.4 m ahead
    )  # fmt: skip
    top_row = frame[0, 0, 0]
    assert (top_row == 224).sum() >= 2  # the pixels of its disc inside the frame, every time


def crowd_case(worlds: int = 256):
    env = gdrl.make_env(batch_size=[worlds], pool_size=8, pedestrians={"count": 6})
    env.reset()
    for _ in range(3):
        env.rand_step()
    crowd = env.crowd
    g = torch.Generator().manual_seed(7)
    positions = crowd.position[:, :2] + torch.randn(worlds, 2, 2, generator=g)
    others = (positions, torch.randn(worlds, 2, 2, generator=g))
    map_index = env.pool.map_index[env._episode]
    args = (crowd.position, crowd.velocity, crowd.goal, crowd.speed, crowd.radius, map_index)
    return env, crowd, args, others


def test_a_crowd_step_is_as_close_to_float64_as_the_reference():
    env, crowd, args, others = crowd_case()
    kw = dict(cfg=crowd.cfg, grids=env.pool.grids, normal=crowd.normal)
    position, velocity = kernels.walk(*args, others, 0.5, **kw)
    reference, _ = _integrate(*args, others, 0.5, **kw)
    g = env.pool.grids
    g64 = GridStack(
        g.occupied, g.inflated, g.clearance.double(), g.distance.double(), g.resolution,
        g.origin, g.safety_margin,
    )  # fmt: skip
    double = lambda t: t.double() if t.is_floating_point() else t  # noqa: E731
    exact, _ = _integrate(
        *map(double, args), tuple(map(double, others)), 0.5, cfg=crowd.cfg, grids=g64,
        normal=crowd.normal.double(),
    )  # fmt: skip
    moved = (reference - crowd.position).abs().amax()
    assert moved > 0.05  # they walked
    kernel_error = (position.double() - exact).abs().amax()
    reference_error = (reference.double() - exact).abs().amax()
    # The elliptic repulsion is ill-conditioned in float32 (both are off by up to 1e-3 m at
    # a few close pairs); the kernel is to be no worse than the tensor code.
    assert kernel_error <= max(2 * reference_error, 1e-5)
    assert (position.double() - exact).abs().median() < 1e-5
    assert torch.isfinite(velocity).all()


def test_pair_clearance_matches():
    g = torch.Generator().manual_seed(8)
    poses = torch.randn(100, 3, generator=g)
    follower, centres = torch.randn(100, 2, generator=g), torch.randn(100, 5, 2, generator=g)
    radii = torch.rand(100, 5, generator=g) * 0.3
    robot, to_centre = kernels.pair_clearance(poses, (0.3, 0.2), follower, centres, radii)
    assert torch.allclose(robot, box_clearance(poses, 0.3, 0.2, centres, radii), atol=1e-5)
    expected = disc_clearance(follower.unsqueeze(1), centres, radii)
    assert torch.allclose(to_centre, expected, atol=1e-5)
    assert (robot < 0).any() and (robot > 0).any()  # contacts and gaps both checked


def test_the_pair_step_matches_the_kinematics_to_the_last_bits():
    """Random states, speeds (negative too) and turn rates, with headings up to 1e3 rad, turn
    rates exactly 0 and 1e-8, and headings of exactly +-pi: the kernel and
    :func:`gdrl.sim.kinematics.step` agree within 2e-6 (a float32 ulp or two of positions up to
    10 m and of the headings before wrapping), nearly all of them exactly."""
    from gdrl.sim import kinematics

    g = torch.Generator().manual_seed(11)
    state = torch.randn(4096, 4, generator=g) * 3
    v, omega = torch.rand(4096, generator=g) - 0.3, torch.randn(4096, generator=g)
    omega[:64], omega[64:128] = 0.0, 1e-8
    state[128:192, 2:] = 1e3 * torch.randn(64, 2, generator=g)
    state[192:256, 2], state[256:320, 3] = math.pi, -math.pi
    for substeps in (1, 4):
        kw = dict(cane_length=1.5, hitch_offset=0.25, substeps=substeps)
        reference = kinematics.step(state, v, omega, 0.5, **kw)
        got = kernels.pair_step(state, v, omega, 0.5, **kw)
        assert got.dtype == torch.float32
        assert torch.allclose(got, reference, rtol=0.0, atol=2e-6)
        assert (got == reference).float().mean() > 0.95
    assert (got[:, 2:] > -math.pi).all() and (got[:, 2:] <= math.pi).all()
    for bad in (0, 2.5):
        with pytest.raises(ValueError, match="substeps"):
            kernels.pair_step(state, v, omega, 0.5, cane_length=1.5, hitch_offset=0.0, substeps=bad)
        with pytest.raises(ValueError, match="substeps"):
            kinematics.step(state, v, omega, 0.5, cane_length=1.5, hitch_offset=0.0, substeps=bad)
    with pytest.raises(ValueError, match="cane_length"):
        kernels.pair_step(state, v, omega, 0.5, cane_length=0.0, hitch_offset=0.0)


def test_kinematics_step_takes_the_kernel_only_where_it_can(monkeypatch):
    """``backend="auto"`` runs float32 ``(B, 4)`` CPU states in the kernel, scalars for speed
    and turn rate included; float64 states, other shapes, gradients and ``backend="torch"`` stay
    on the tensor code; the env and the planners' model pass the env's backend."""
    from gdrl.sim import kinematics

    calls = []
    pair_step = kernels.pair_step
    monkeypatch.setattr(kernels, "pair_step", lambda *a, **k: calls.append(1) or pair_step(*a, **k))
    kw = dict(cane_length=1.5, hitch_offset=0.25)
    state = torch.randn(8, 4)
    fast = kinematics.step(state, 0.3, 0.1, 0.5, backend="auto", **kw)
    assert len(calls) == 1
    assert torch.equal(fast, pair_step(state, 0.3, 0.1, 0.5, **kw))
    for args in ((state.double(),), (state[0],), (state.requires_grad_(),)):
        kinematics.step(*args, 0.3, 0.1, 0.5, backend="auto", **kw)
    kinematics.step(state.detach(), 0.3, 0.1, 0.5, backend="torch", **kw)
    assert len(calls) == 1
    env = gdrl.make_env(batch_size=[4], pool_size=4)
    env.rand_step(env.reset())
    assert len(calls) == 2  # the env's own step
    from gdrl.baselines.model import model_step

    env.reset()
    current = TensorDict({"state": env._state, "level": env._speed_level, "speed": env._speed,
                          "turn_rate": env._turn_rate, "target": env._target_index}, [4])  # fmt: skip
    model_step(env, current, torch.zeros(4, dtype=torch.long), env._episode)
    assert len(calls) == 3  # and the planners' model of it


def test_the_env_observes_the_same_world_with_either_backend():
    make = lambda backend: gdrl.make_env(batch_size=[32], pool_size=8, backend=backend)  # noqa: E731
    kernel, reference = make("kernel"), make("torch")
    torch.manual_seed(0)
    a, b = kernel.reset(), reference.reset()
    for _ in range(10):
        action = torch.randint(kernel.n_actions, (32,))
        a["action"], b["action"] = action, action.clone()
        a = kernel.step(a)["next"]
        b = reference.step(b)["next"]
        assert (a["observation"] - b["observation"]).abs().max() < 1e-4  # the ranges' rounding
        assert torch.equal(a["done"], b["done"])


def test_the_backend_switch_and_its_errors(monkeypatch):
    with pytest.raises(ValueError, match="backend must be one of"):
        kernels.uses_kernel("numba", "cpu")
    with pytest.raises(ValueError, match=r"env\.backend must be one of"):
        gdrl.make_env(batch_size=[1], pool_size=1, backend="fast")
    assert kernels.uses_kernel("auto", "cpu") and not kernels.uses_kernel("torch", "cpu")
    assert not kernels.uses_kernel("auto", "meta")
    with pytest.raises(ValueError, match="no fused kernel for meta"):
        kernels.uses_kernel("kernel", "meta")
    # without numba, "auto" is the tensor code and "kernel" an error naming what to install
    monkeypatch.setattr(kernels, "_cpu", lambda: None)
    assert not kernels.uses_kernel("auto", "cpu")
    with pytest.raises(ValueError, match="the CPU needs numba"):
        kernels.uses_kernel("kernel", "cpu")
    grids = stack(open_grid(20, 20))
    ranges = cast_rays(grids, torch.zeros(1, dtype=torch.long), torch.tensor([[2.0, 2.0]]),
                       torch.zeros(1, 1), 10.0)  # fmt: skip
    assert ranges.item() == pytest.approx(1.8, abs=1e-3)  # the wall at x = 3.8 m


def test_the_one_ray_march_of_the_cuda_kernel_agrees_on_the_cpu():
    """``rays.march_ray``, what each CUDA thread runs, compiled here for the CPU."""
    from numba import njit

    from gdrl.sim.kernels.rays import march_ray

    grids = stack(*random_maps(2, 60, 9))
    map_index, origins, angles = random_rays(grids, 20, 8, 9)
    reference = cast_rays(grids, map_index, origins, angles, 10.0, backend="torch")
    field = grids.march_field.reshape(-1).numpy()
    h, w = grids.shape
    starts = grids.cell_coordinates(origins).numpy()
    t_max = np.float32(10.0 / grids.resolution)
    one = njit(lambda base, sx, sy, dx, dy: march_ray(field, base, w + 2, w, h, sx, sy, dx, dy, t_max, 40))  # fmt: skip
    for b in range(20):
        base = int(map_index[b]) * (h + 2) * (w + 2) + (w + 2) + 1
        for r in range(8):
            dx, dy = np.float32(torch.cos(angles[b, r])), np.float32(torch.sin(angles[b, r]))
            t, finished = one(base, np.float32(starts[b, 0]), np.float32(starts[b, 1]), dx, dy)
            assert finished
            assert abs(t * grids.resolution - float(reference[b, r])) <= 1e-5


def test_the_serial_and_parallel_builds_are_cached_apart():
    """numba's disk cache names an entry by the function's qualified name: were the two builds
    of a loop one function, the build saved first would serve both."""
    from gdrl.sim.kernels import cpu

    for name in ("cast", "contacts", "render", "walk", "gaps", "move"):
        serial, parallel = getattr(cpu, f"{name}_serial"), getattr(cpu, f"{name}_parallel")
        # the file names numba's cache gives the entries (numba.core.caching)
        assert serial._cache._impl.filename_base != parallel._cache._impl.filename_base, name
        assert parallel.targetoptions["parallel"] and not serial.targetoptions.get("parallel")


def _one_ray_at_a_time():
    """The march of one ray to its end with the int64 cell of :func:`rays.cell`, each step as
    the kernel's steps were before they were vector loops: the oracle of the vector march."""
    from numba import float32, njit

    from gdrl.sim.kernels.rays import EPS_CELLS, axis, cell

    @njit
    def march(field, base, stride, width, height, sx, sy, dx, dy, t_max, iterations):
        px, ox, ix = axis(dx)
        py, oy, iy = axis(dy)
        t, finished = float32(0.0), False
        for k in range(iterations + 1):
            x, y = sx + dx * t, sy + dy * t
            cx, cy = cell(x, px, width), cell(y, py, height)
            value = field[base + cy * stride + cx]
            finished = (value < 0) | (t >= t_max)
            if finished or k == iterations:
                break
            gap = min((float32(cx) + ox - x) * ix, (float32(cy) + oy - y) * iy)
            t = t + max(gap + float32(EPS_CELLS), value)
        return min(t, t_max), finished

    return march


@pytest.mark.parametrize("worlds", [5, 300])  # the serial build; the parallel one
def test_the_vector_march_equals_a_ray_at_a_time_to_the_bit(worlds):
    grids = stack(*random_maps(3, 70, 8), resolution=0.2)
    map_index, origins, angles = random_rays(grids, worlds, 37, 8)
    origins[:3] = torch.tensor([[-3.0, 2.0], [2.0, 50.0], [0.0, 0.0]])  # off the map, the corner
    march = _one_ray_at_a_time()
    field = grids.march_field.reshape(-1).numpy()
    h, w = grids.shape
    starts = grids.cell_coordinates(origins).numpy()
    flat = angles.reshape(-1).to(torch.float32)
    dx, dy = torch.cos(flat).numpy(), torch.sin(flat).numpy()
    for max_range, budget in ((10.0, 40), (30.0, 1), (30.0, 7), (30.0, 8), (30.0, 9)):
        ranges, done = kernels.cast_rays(
            grids, map_index, origins, angles, max_range, max_iterations=budget
        )
        t_max = np.float32(max_range / grids.resolution)
        for ray in range(0, flat.numel(), 7):
            b = ray // angles.shape[1]
            base = int(map_index[b]) * (h + 2) * (w + 2) + (w + 2) + 1
            t, finished = march(
                field, base, w + 2, w, h, starts[b, 0], starts[b, 1], dx[ray], dy[ray], t_max,
                budget,
            )  # fmt: skip
            assert np.float32(t * np.float32(grids.resolution)) == ranges.view(-1)[ray].item()
            assert finished == done.view(-1)[ray].item()


def test_the_march_locates_every_position_inside_the_padded_field():
    """A cell of ``locate`` is one of the map's or of its ring of obstacle cells, whatever the
    position: NaN, infinite, huge, just off the map."""
    from numba import njit

    from gdrl.sim.kernels.rays import locate

    locate = njit(locate)  # compiled, as the kernels run it
    w, h = np.float32(40.0), np.float32(30.0)
    low, high = -(42 + 1), 30 * 42 + 40  # cell (-1, -1) and cell (W, H) from the map's (0, 0)
    odd = [float("nan"), float("inf"), -float("inf"), 1e30, -1e30, -2.5, -1.0, 41.5, 40.0, 3.25]
    for x in odd:
        for y in odd:
            for offset in (0.0, 1.0):
                o = np.float32(offset)
                index, _, _ = locate(
                    np.float32(x), np.float32(y), np.float32(1.0), np.float32(0.0), o,
                    np.float32(1.0), o, np.float32(1.0), np.float32(0.0), w, h, np.int32(42),
                )  # fmt: skip
                assert low <= index <= high, (x, y, offset)


def test_maps_too_large_for_int32_indices_are_refused():
    """The kernels index a map's cells in int32: a map of 2**31 cells or more is refused before
    any ray is cast (no map of 46,339 x 46,339 cells is built: only its shape is read)."""
    from types import SimpleNamespace

    grids = SimpleNamespace(march_field=torch.zeros(1, 1, 1), shape=(46_339, 46_339))
    one = (grids, torch.zeros(1, dtype=torch.long), torch.zeros(1, 2), torch.zeros(1, 1), 10.0)
    with pytest.raises(ValueError, match="too large for the ray kernels"):
        kernels.cast_rays(*one, max_iterations=40)
