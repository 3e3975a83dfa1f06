"""Decision time of the classical baselines for a batch of worlds, on held-out episodes.

    python benchmarks/baselines.py --json outputs/bench/baselines.json

For each scenario it builds the evaluation env of ``python -m gdrl.evaluate`` (``--worlds``
held-out episodes, one per world) and times, in interleaved rounds (``--rounds``), the median of:

* one batched decision of ``pursuit`` and ``lookahead`` from the episodes' start states
  (milliseconds per step, all worlds at once);
* one lattice plan for every world from its start (seconds per batch, and per episode).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import torch
from _records import write_records  # benchmarks/ is on sys.path when run as a script
from tensordict import TensorDict

import gdrl
from gdrl.baselines import LatticePlanner, LookaheadPolicy, PursuitPolicy
from gdrl.baselines.model import model_state

SCENARIOS = {
    "random": {},
    "corridor": {},
    "map:floor": {"scenario": "map", "map_file": "examples/maps/floor.yaml"},
}


def _env(scenario: str, worlds: int):
    extra = SCENARIOS[scenario] or {"scenario": scenario}
    env = gdrl.GuideDogEnv(
        batch_size=[worlds], pool_size=worlds, scenario_seed=100000, **extra
    )  # the held-out pool of gdrl.evaluate
    start = TensorDict({"start_episode": torch.arange(worlds).reshape(worlds, 1)}, [worlds])
    return env, env.reset(start)


def _timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def _measure(scenario: str, worlds: int, rounds: int) -> dict:
    env, td = _env(scenario, worlds)
    pursuit, lookahead = PursuitPolicy.for_env(env), LookaheadPolicy(env)
    planner = LatticePlanner(env)
    start, episode = model_state(td, env), td["episode_index"][:, 0]
    times = {"pursuit": [], "lookahead": [], "lattice": []}
    for _ in range(rounds):  # interleaved, so a busy spell of the machine hits all three
        times["pursuit"].append(_timed(lambda: pursuit(td.clone())) * 1000)
        times["lookahead"].append(_timed(lambda: lookahead(td.clone())) * 1000)
        times["lattice"].append(_timed(lambda: planner.plan(start, episode)))
    median = {k: statistics.median(v) for k, v in times.items()}
    return {
        "scenario": scenario,
        "worlds": worlds,
        "pursuit_ms_per_step": median["pursuit"],
        "lookahead_ms_per_step": median["lookahead"],
        "lattice_s_per_plan_batch": median["lattice"],
        "lattice_s_per_episode": median["lattice"] / worlds,
    }


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--json", type=Path)
    parser.add_argument("--worlds", type=int, default=64)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), choices=SCENARIOS)
    args = parser.parse_args(argv)
    if args.worlds < 1 or args.rounds < 1:
        parser.error("--worlds and --rounds must be >= 1")
    records = []
    print(
        f"{'scenario':<10} {'pursuit ms':>10} {'lookahead ms':>12} {'lattice s':>10} {'s/episode':>9}"
    )
    for scenario in args.scenarios:
        row = _measure(scenario, args.worlds, args.rounds)
        records.append(row)
        print(
            f"{scenario:<10} {row['pursuit_ms_per_step']:>10.2f} "
            f"{row['lookahead_ms_per_step']:>12.1f} {row['lattice_s_per_plan_batch']:>10.2f} "
            f"{row['lattice_s_per_episode']:>9.3f}",
            flush=True,
        )
    if args.json:
        write_records(args.json, records)
    return records


if __name__ == "__main__":
    main()
