"""The LiDAR march alone: numba's CPU kernel against the tensor reference, and the kernel with
its chunks' live rays compacted every ``compact_every`` sweeps (default 8) against other counts.

    python benchmarks/march.py --json outputs/bench/march.json
    python benchmarks/march.py --batch-sizes 1024 --compact-every 8 2 4 16 40 --no-reference

The rays are those of ``GuideDogEnv`` (64 beams a world) after 30 steps of random actions from
a reset, so the poses are spread over the maps as in training. Each setting casts the same rays;
the settings take their timed rounds in turn (in reverse order every other round), and a time is
the median round of ``--casts`` casts. The kernel's ranges must be equal for every
``compact_every``; each row gives its largest difference to the first row's ranges [m] and how
many rays differ by more than 1e-5 m.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import torch
from _records import write_records  # benchmarks/ is on sys.path when run as a script

import gdrl
from gdrl.sim import kernels
from gdrl.sim.lidar import cast_rays


def _rays(batch: int, seed: int = 0):
    """``(grids, map_index, origins, angles, max_range, max_iterations)`` of ``batch`` worlds."""
    env = gdrl.make_env(batch_size=[batch], pool_size=64, seed=seed)
    td = env.reset()
    generator = torch.Generator().manual_seed(seed)
    for _ in range(30):
        td["action"] = torch.randint(env.n_actions, (batch,), generator=generator)
        _, td = env.step_and_maybe_reset(td)
    pose, map_index = td["robot_pose"], td["map_index"].squeeze(-1)
    angles = pose[:, 2:3] + env.beams
    lidar = env.lidar
    return env.pool.grids, map_index, pose[:, :2], angles, lidar.max_range, lidar.max_iterations


def _settings(rays, every: list[int], reference: bool) -> dict:
    grids, map_index, origins, angles, max_range, iterations = rays
    common = (grids, map_index, origins, angles, max_range)
    out = {}
    for e in every:
        out[f"kernel, compact_every={e}"] = lambda e=e: kernels.cast_rays(
            *common, max_iterations=iterations, compact_every=e
        )[0]
    if reference:
        for compiled in (False, True):
            name = "tensor reference" + (", compiled" if compiled else ", eager")
            out[name] = lambda c=compiled: cast_rays(
                *common, max_iterations=iterations, backend="torch", compile=c
            )
    return out


def measure(batch: int, every: list[int], reference: bool, rounds: int, casts: int) -> list[dict]:
    rays = _rays(batch)
    settings = _settings(rays, every, reference)
    ranges = {name: cast() for name, cast in settings.items()}  # also compiles and warms up
    kernel = ranges[f"kernel, compact_every={every[0]}"]
    for name, value in ranges.items():
        if name.startswith("kernel") and not torch.equal(value, kernel):
            raise RuntimeError(f"{name}: other ranges than the first kernel row's")
    times = {name: [] for name in settings}
    for r in range(rounds):
        order = list(settings) if r % 2 == 0 else list(reversed(settings))
        for name in order:
            start = time.perf_counter()
            for _ in range(casts):
                settings[name]()
            times[name].append((time.perf_counter() - start) / casts * 1e3)
    base = statistics.median(times[f"kernel, compact_every={every[0]}"])
    return [
        {
            "march": name,
            "batch_size": batch,
            "rays": rays[3].numel(),
            "ms_per_cast": statistics.median(t),
            "relative_to_first": statistics.median(t) / base,
            "max_abs_diff_m": (ranges[name] - kernel).abs().max().item(),
            "rays_over_1e-5_m": int(((ranges[name] - kernel).abs() > 1e-5).sum()),
            "threads": torch.get_num_threads(),
        }
        for name, t in times.items()
    ]


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--json", type=Path)
    parser.add_argument("--batch-sizes", type=int, nargs="+", default=[64, 1024, 4096])
    parser.add_argument("--compact-every", type=int, nargs="+", default=[8, 2])
    parser.add_argument("--no-reference", action="store_true", help="time the kernel only")
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--casts", type=int, default=10, help="casts per timed round")
    args = parser.parse_args(argv)
    if args.rounds < 1 or args.casts < 1 or min(args.batch_sizes) < 1:
        parser.error("--rounds, --casts and --batch-sizes must be >= 1")
    if min(args.compact_every) < 1:
        parser.error("--compact-every must be >= 1")
    records = []
    print(
        f"{'march':<32} {'B':>6} {'ms/cast':>9} {'x first':>8} {'max |diff| m':>13} {'> 1e-5 m':>9}"
    )
    for batch in args.batch_sizes:
        for rec in measure(
            batch, args.compact_every, not args.no_reference, args.rounds, args.casts
        ):
            records.append(rec)
            print(
                f"{rec['march']:<32} {batch:>6} {rec['ms_per_cast']:>9.2f} "
                f"{rec['relative_to_first']:>8.2f} {rec['max_abs_diff_m']:>13.1e} "
                f"{rec['rays_over_1e-5_m']:>9}"
            )
    if args.json:
        write_records(args.json, records)
    return records


if __name__ == "__main__":
    main()
