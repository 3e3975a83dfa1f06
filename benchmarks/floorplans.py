"""Floor plans and their feasibility: how many drawn episodes the lattice oracle rejects (and
proves infeasible), what its check costs, and the episodes' difficulty; then the oracle's
settings against ``policy=lattice``'s on the same unchecked draws, in one run.

    python benchmarks/floorplans.py --episodes 64 --json outputs/bench/floorplans.json

A measurement of the scenario and of its oracle (`docs/world.md#floor-plans`).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch
from _records import write_records  # benchmarks/ is on sys.path when run as a script

from gdrl import GuideDogEnv
from gdrl.baselines import LatticePlanner
from gdrl.baselines.feasibility import ORACLE
from gdrl.world.difficulty import LEVELS


def checked_pool(episodes: int, seed: int) -> dict:
    """A floor-plan pool built with the oracle: what it rejected, and the kept episodes."""
    began = time.perf_counter()
    env = GuideDogEnv(batch_size=[1], scenario="floorplan", pool_size=episodes, scenario_seed=seed)
    report, pool = env.feasibility, env.pool
    levels = torch.bincount(pool.difficulty, minlength=len(LEVELS)).tolist()
    return {
        "kind": "checked_pool",
        "episodes": episodes,
        "seconds": time.perf_counter() - began,
        "drawn": report.checked,
        "rejected": report.rejected,
        "rejected_share": report.rejected_share,
        "proven_infeasible": report.exhausted,
        "oracle_seconds": report.seconds,
        "levels": dict(zip(LEVELS, levels, strict=True)),
        "route_m_median": float(pool.path_length.median()),
        "narrowest_m_median": float(pool.narrowest.median()),
    }


def settings(episodes: int, seed: int) -> list[dict]:
    """The oracle's and ``policy=lattice``'s settings on the same unchecked draws."""
    env = GuideDogEnv(
        batch_size=[1],
        scenario="floorplan",
        pool_size=episodes,
        scenario_seed=seed,
        feasibility="none",
    )
    rows = []
    for name, kwargs in (("oracle", ORACLE), ("policy=lattice", {})):
        began = time.perf_counter()
        plan = LatticePlanner(env, **kwargs).plan_episodes()
        rows.append(
            {
                "kind": "settings",
                "settings": name,
                "episodes": episodes,
                "seconds": time.perf_counter() - began,
                "found": float(plan.found.float().mean()),
                "exhausted": float(plan.exhausted.float().mean()),
            }
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=64)
    parser.add_argument("--seed", type=int, default=100000)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    if args.episodes < 1:
        parser.error("--episodes must be >= 1")
    records = [checked_pool(args.episodes, args.seed), *settings(args.episodes, args.seed + 1)]
    for r in records:
        print({k: round(v, 3) if isinstance(v, float) else v for k, v in r.items()})
    if args.json is not None:
        write_records(args.json, records)


if __name__ == "__main__":
    main()
