"""How each crowd model walks: 8 people a world in a 12 x 8 m room with a 2 x 2 m pillar and a
guide pair standing where the env put it, the crowd stepped alone.

    python benchmarks/crowd_models.py --json outputs/bench/crowd_models.json
    python benchmarks/crowd_models.py --models orca --worlds 16 --steps 625

Per model (``env.pedestrians.model``): the people's mean speed over their preferred one, the
share of person-steps that moved under 1 cm, the deepest overlap between two people and between
a person and the pair's bodies (negative: overlap [m]), and the seconds the crowd's steps took.
The cost inside the env is ``benchmarks/env_throughput.py --models``'s.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
import yaml
from _records import write_records  # benchmarks/ is on sys.path when run as a script
from PIL import Image

import gdrl
from gdrl.sim.crowd import MODELS
from gdrl.sim.people import PairBodies, nearest


def room(folder: Path) -> str:
    """The room as a ROS map pair in ``folder``: 12 x 8 m at 0.1 m, the pillar off centre."""
    occupied = np.zeros((80, 120), dtype=bool)
    occupied[[0, -1], :] = occupied[:, [0, -1]] = True
    occupied[30:50, 55:65] = True
    Image.fromarray(np.where(occupied, 0, 254).astype(np.uint8), mode="L").save(folder / "room.pgm")
    meta = {"image": "room.pgm", "resolution": 0.1, "origin": [0.0, 0.0, 0.0], "negate": 0,
            "occupied_thresh": 0.65, "free_thresh": 0.196}  # fmt: skip
    (folder / "room.yaml").write_text(yaml.safe_dump(meta))
    return str(folder / "room.yaml")


def _pair_sources(env, state):
    """What the model's people avoid: the pair's bodies, or (social force) two moving points."""
    if env.crowd.cfg.model != "social_force":
        return PairBodies.between(env.pair, state, state, env.dt)
    follower = env.pair.follower_pose(state)[:, :2]
    return torch.stack((state[:, :2], follower), 1), torch.zeros(state.shape[0], 2, 2)


def measure(map_file: str, model: str, worlds: int, steps: int, seed: int) -> dict:
    env = gdrl.GuideDogEnv(batch_size=[worlds], pool_size=1, scenario="map", map_file=map_file,
                           pedestrians={"count": 8, "model": model}, lidar={"compile": False},
                           seed=seed)  # fmt: skip
    env.reset()
    state = env._state.clone()
    map_index = env.pool.map_index[env._episode]
    bodies, sources = PairBodies.between(env.pair, state, state, env.dt), _pair_sources(env, state)
    crowd, n = env.crowd, env.crowd.speed.shape[1]
    walked = still = seconds = 0.0
    people = pair = math.inf
    for _ in range(steps):
        before = crowd.position
        start = time.perf_counter()
        crowd.step(env.dt, map_index, sources, env.rng)
        seconds += time.perf_counter() - start
        moved = (crowd.position - before).norm(dim=-1)
        walked += (moved / env.dt / crowd.speed).mean().item()
        still += (moved < 0.01).float().mean().item()
        apart = (crowd.position.unsqueeze(2) - crowd.position.unsqueeze(1)).norm(dim=-1)
        apart = apart - crowd.radius.unsqueeze(2) - crowd.radius.unsqueeze(1)
        people = min(people, (apart + torch.eye(n) * 1e9).min().item())
        pair = min(pair, nearest(bodies, crowd.position, crowd.radius)[0].min().item())
    return {"model": model, "worlds": worlds, "steps": steps, "speed_share": walked / steps,
            "still_share": still / steps, "min_people_gap_m": people, "min_pair_gap_m": pair,
            "crowd_seconds": seconds}  # fmt: skip


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--json", type=Path, help="write the records here")
    parser.add_argument("--models", nargs="+", default=list(MODELS), choices=MODELS)
    parser.add_argument("--worlds", type=int, default=64)
    parser.add_argument("--steps", type=int, default=160, help="env steps of 0.5 s")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if args.worlds < 1 or args.steps < 1:
        parser.error("--worlds and --steps must be >= 1")
    torch.set_grad_enabled(False)
    records = []
    print(
        f"{'model':>13} {'speed/pref':>10} {'still':>6} {'people gap':>10} {'pair gap':>9} {'s':>6}"
    )
    with tempfile.TemporaryDirectory() as folder:
        map_file = room(Path(folder))
        for model in args.models:
            rec = measure(map_file, model, args.worlds, args.steps, args.seed)
            records.append(rec)
            print(f"{model:>13} {rec['speed_share']:>10.3f} {rec['still_share']:>6.3f} "
                  f"{rec['min_people_gap_m']:>10.3f} {rec['min_pair_gap_m']:>9.3f} "
                  f"{rec['crowd_seconds']:>6.1f}", flush=True)  # fmt: skip
    if args.json:
        write_records(args.json, records)
    return records


if __name__ == "__main__":
    main()
