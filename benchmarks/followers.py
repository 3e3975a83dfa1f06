"""What the follower models cost: env steps per second of each ``env.follower.model`` against
the rigid cane, the vector observation on random maps, in one run, interleaved, median over
repeats.

    python benchmarks/followers.py --json outputs/bench/followers.json

The perturbations of ``experiment=randomised`` (``--faults``) are measured the same way.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import torch
import yaml
from _records import write_records  # benchmarks/ is on sys.path when run as a script

import gdrl
from gdrl.sim.followers import FOLLOWER_MODELS

EXPERIMENT = Path(__file__).resolve().parents[1] / "conf" / "experiment" / "randomised.yaml"
RANDOMISED = yaml.safe_load(EXPERIMENT.read_text())["env"]["perturbations"]


def make(model: str, batch: int, faults: bool):
    extra = {"perturbations": RANDOMISED} if faults else {}
    env = gdrl.GuideDogEnv(batch_size=[batch], pool_size=64, follower={"model": model}, **extra)
    td = env.reset()
    actions = torch.randint(env.n_actions, (64, batch), generator=torch.Generator().manual_seed(0))
    return env, td, actions


def steps_per_second(env, td, actions, steps: int) -> float:
    began = time.perf_counter()
    for i in range(steps):  # env.step_and_maybe_reset, as a collector steps it
        td["action"] = actions[i % len(actions)]
        _, td = env.step_and_maybe_reset(td)
    return steps * env.batch_size[0] / (time.perf_counter() - began)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=1024)
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    if min(args.batch, args.steps, args.repeats) < 1:
        parser.error("--batch, --steps and --repeats must be >= 1")
    variants = [(m, False) for m in FOLLOWER_MODELS] + [("rigid", True), ("mixed", True)]
    envs = {v: make(v[0], args.batch, v[1]) for v in variants}
    for env, td, actions in envs.values():  # warm-up: kernels compiled, caches filled
        steps_per_second(env, td, actions, 5)
    rates = {v: [] for v in variants}
    for _ in range(args.repeats):  # interleaved, so that the machine's noise hits all alike
        for v, (env, td, actions) in envs.items():
            rates[v].append(steps_per_second(env, td, actions, args.steps))
    base = statistics.median(rates[("rigid", False)])
    rows = []
    for (model, faults), values in rates.items():
        median = statistics.median(values)
        rows.append({"model": model, "faults": faults, "batch": args.batch,
                     "steps_per_s": median, "vs_rigid": median / base})  # fmt: skip
        label = model + (" + faults" if faults else "")
        print(f"{label:18s} {median:10.0f} steps/s  {median / base:.3f} of rigid")
    if args.json:
        write_records(Path(args.json), rows)


if __name__ == "__main__":
    main()
