"""Ray casting: hit, inside and miss cases with known distances, and agreement with brute force."""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest
import torch

from gdrl.sim.lidar import beam_angles, cast_rays, lidar_scan
from tests.conftest import open_grid, stack


def wall_at_x(x_m: float, res: float = 0.2, h: int = 100, w: int = 100):
    grid = open_grid(h, w, wall=False)
    grid[:, round(x_m / res) :] = True
    return grid


# every known answer holds for the tensor reference and for numba's kernel (gdrl.sim.kernels)
both = pytest.mark.parametrize("backend", ["torch", "kernel"])


def cast(grids, origins, angles, max_range=10.0, **kw):
    kw.setdefault("backend", "torch")
    origins = torch.as_tensor(origins, dtype=torch.float32)
    angles = torch.as_tensor(angles, dtype=torch.float32)
    index = torch.zeros(origins.shape[0], dtype=torch.long)
    return cast_rays(grids, index, origins, angles, max_range, **kw)


@both
def test_ray_hits_wall_at_two_metres(backend):
    grids = stack(wall_at_x(12.0))
    r = cast(grids, [[10.0, 7.3]], [[0.0]], backend=backend)
    assert r.item() == pytest.approx(2.0, abs=1e-3)


@both
def test_oblique_ray_hits_wall_at_known_distance(backend):
    grids = stack(wall_at_x(12.0))
    r = cast(grids, [[10.0, 7.3]], [[math.radians(60)]], backend=backend)
    assert r.item() == pytest.approx(2.0 / math.cos(math.radians(60)), abs=1e-3)


@both
def test_axis_parallel_rays_on_cell_boundaries(backend):
    # Regression: a ray running exactly along a cell boundary used to crawl by 1e-4 cells.
    grids = stack(wall_at_x(12.0))
    # y exactly on a cell boundary, heading along x and along -y towards the map edge
    r = cast(grids, [[10.0, 7.2], [10.0, 7.2]], [[0.0], [-math.pi / 2]], backend=backend)
    assert r[0].item() == pytest.approx(2.0, abs=1e-3)
    assert r[1].item() == pytest.approx(7.2, abs=1e-3)  # the outside of the map is a wall


@both
def test_inside_obstacle_is_zero_and_miss_is_max_range(backend):
    grids = stack(wall_at_x(12.0))
    r = cast(grids, [[13.0, 5.0], [5.0, 10.0]], [[0.0], [math.pi]], max_range=3.0, backend=backend)
    assert r[0].item() == 0.0
    assert r[1].item() == pytest.approx(3.0)


@both
def test_beam_zero_ahead_counter_clockwise(backend):
    beams = beam_angles(8)
    assert beams.tolist() == pytest.approx([i * math.pi / 4 for i in range(8)])
    grid = open_grid(100, 100, wall=False)
    grid[58:, :] = True  # wall from y = 11.6 m
    grids = stack(grid)
    # robot at (10, 10.1) facing +x: the wall is on its left, 1.5 m away, seen by beam 2 (90 deg)
    pose = torch.tensor([[10.0, 10.1, 0.0]])
    r = lidar_scan(grids, torch.zeros(1, dtype=torch.long), pose, beams, 10.0, backend=backend)
    assert r[0, 2].item() == pytest.approx(1.5, abs=1e-3)
    # rotate the robot by +90 deg: now the wall is ahead, beam 0
    pose = torch.tensor([[10.0, 10.1, math.pi / 2]])
    r = lidar_scan(grids, torch.zeros(1, dtype=torch.long), pose, beams, 10.0, backend=backend)
    assert r[0, 0].item() == pytest.approx(1.5, abs=1e-3)


def brute_force(occupied: np.ndarray, res: float, origin, angle, max_range, step=0.002):
    ts = np.arange(0.0, max_range, step)
    xs = origin[0] + ts * math.cos(angle)
    ys = origin[1] + ts * math.sin(angle)
    cols, rows = np.floor(xs / res).astype(int), np.floor(ys / res).astype(int)
    h, w = occupied.shape
    inside = (cols >= 0) & (cols < w) & (rows >= 0) & (rows < h)
    hit = ~inside
    hit[inside] = occupied[rows[inside], cols[inside]]
    first = np.argmax(hit)
    return ts[first] if hit.any() else max_range


def cluttered(size: int, blocks: int, largest: int, seed: int) -> np.ndarray:
    """A walled square grid with random rectangular blocks."""
    rng = np.random.default_rng(seed)
    grid = open_grid(size, size)
    for _ in range(blocks):
        r, c = rng.integers(1, size - 5, size=2)
        grid[r : r + rng.integers(1, largest), c : c + rng.integers(1, largest)] = True
    return grid


@both
def test_agrees_with_brute_force_marching_on_random_maps(backend):
    grid = cluttered(60, 25, 6, seed=1)
    rng = np.random.default_rng(1)
    res = 0.2
    grids = stack(grid, resolution=res)
    free = np.argwhere(~grid)
    picks = free[rng.choice(len(free), 40)]
    origins = (picks[:, ::-1] + rng.uniform(0.05, 0.95, size=(40, 2))) * res
    angles = rng.uniform(-math.pi, math.pi, size=(40, 6))
    ranges, converged = cast(
        grids, origins, angles, max_range=8.0, return_converged=True, backend=backend
    )
    assert converged.all()
    ranges = ranges.numpy().astype(np.float64)
    marched = np.array(
        [
            [brute_force(grid, res, o, a, 8.0) for a in row]
            for o, row in zip(origins, angles, strict=True)
        ]
    )
    # Marching in 2 mm steps finds no obstacle before the caster's hit...
    assert (marched >= ranges - 0.003).all()
    # ...and the caster's hit is real: just past it the ray is in an occupied cell (or off the map).
    # (Marching can miss a corner the ray clips for under 2 mm; the caster cannot.)
    direction = np.stack((np.cos(angles), np.sin(angles)), axis=-1)
    past = origins[:, None, :] + (ranges[..., None] + 1e-4) * direction
    cols, rows = np.floor(past[..., 0] / res).astype(int), np.floor(past[..., 1] / res).astype(int)
    off_map = (cols < 0) | (cols >= 60) | (rows < 0) | (rows >= 60)
    occupied = off_map | grid[rows.clip(0, 59), cols.clip(0, 59)]
    assert (occupied | (ranges >= 8.0 - 1e-6)).all()
    assert np.mean(np.abs(ranges - marched) < 0.005) > 0.95


@both
def test_too_few_iterations_report_a_lower_bound_and_not_converged(backend):
    grids = stack(wall_at_x(19.0), resolution=0.2)
    full = cast(grids, [[1.0, 1.0]], [[0.05]], max_range=30.0, backend=backend)
    short, converged = cast(
        grids,
        [[1.0, 1.0]],
        [[0.05]],
        max_range=30.0,
        max_iterations=3,
        return_converged=True,
        backend=backend,
    )
    assert not converged.item()
    assert short.item() < full.item()


def test_compacted_and_fixed_size_marches_agree():
    grids = stack(cluttered(80, 30, 8, seed=2))
    origins = torch.rand(50, 2, generator=torch.Generator().manual_seed(0)) * 14 + 1
    angles = torch.rand(50, 32, generator=torch.Generator().manual_seed(1)) * 2 * math.pi
    fixed, conv_fixed = cast(grids, origins, angles, compact=False, return_converged=True)
    compact, conv_compact = cast(grids, origins, angles, compact=True, return_converged=True)
    assert torch.equal(fixed, compact) and torch.equal(conv_fixed, conv_compact)


@pytest.mark.slow
def test_compiled_march_matches_eager():
    grids = stack(wall_at_x(12.0))
    g = torch.Generator().manual_seed(0)
    origins = torch.rand(32, 2, generator=g) * 10 + 1
    angles = torch.rand(32, 16, generator=g) * 2 * math.pi
    eager = cast(grids, origins, angles)
    compiled = cast(grids, origins, angles, compile=True)
    assert torch.allclose(eager, compiled, atol=1e-4)


def test_a_failed_compile_falls_back_to_the_eager_march(monkeypatch):
    from gdrl.sim import lidar

    def broken(*args):
        raise RuntimeError("no C++ compiler")

    monkeypatch.setattr(torch, "compile", lambda fn, **kwargs: broken)
    lidar._compiled_chunk.cache_clear()  # built afresh with the broken compiler, dropped after
    monkeypatch.setattr(lidar, "_compiled_chunk", cache(lidar._compiled_chunk.__wrapped__))
    grids = stack(wall_at_x(12.0))
    origins = torch.tensor([[10.0, 5.0]])
    angles = torch.zeros(1, 1)
    with pytest.warns(RuntimeWarning, match=r"no C\+\+ compiler"):
        compiled = cast(grids, origins, angles, compile=True)
    assert torch.equal(compiled, cast(grids, origins, angles))
    assert compiled[0, 0] == pytest.approx(2.0, abs=1e-3)  # the wall at x = 12 m


def test_bad_input():
    grids = stack(open_grid(10, 10))
    with pytest.raises(ValueError, match="num_beams"):
        beam_angles(0)
    with pytest.raises(ValueError, match="max_range"):
        cast(grids, [[1.0, 1.0]], [[0.0]], max_range=0.0)
    with pytest.raises(ValueError, match="max_iterations"):
        cast(grids, [[1.0, 1.0]], [[0.0]], max_iterations=0)
