"""Decision time of the shields and of the lookahead baselines, numba's kernels against the tensor
code, on a frozen crowd suite's worlds.

    python benchmarks/shield.py --json outputs/bench/shield.json

For each backend (``env.backend``: ``auto``, numba's kernels on the CPU; ``torch``, the tensor
code) it builds the suite's env (one world per episode) as ``gdrl.bench`` does for
``experiment=crowd``, drives an untrained agent ``--warmup`` steps in, and times, in interleaved
rounds (``--rounds``), the median of one batched decision of:

* the agent alone, and under ``shield=map`` and ``shield=crowd`` (their searches roll out
  ``n ** (1 + primitives)`` continuations over 12 steps, a map contact check at every step);
* ``policy=lookahead`` and ``policy=crowd_lookahead``.

The weights do not matter to the cost: every continuation is rolled out whatever the agent
prefers. Each shield's plans are dropped before each decision, so each one searches.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import hydra
import torch
from _records import write_records  # benchmarks/ is on sys.path when run as a script
from tensordict import TensorDict

from gdrl.agent import build_agent
from gdrl.bench.freeze import compose
from gdrl.bench.run import resolve_suites, suite_env
from gdrl.envs.factory import guide_dog_env
from gdrl.shield import shielded

BACKENDS = ("auto", "torch")
SHIELDS = ("map", "crowd")
POLICIES = ("lookahead", "crowd_lookahead")


def _deciders(backend: str, suite_name: str, warmup: int):
    """The env's worlds ``warmup`` steps in, and ``{name: decide(td)}`` for each contender."""
    cfg = compose(["experiment=crowd", f"env.backend={backend}", "compile=false"], "train")
    suite = resolve_suites([suite_name])[0]
    env = suite_env(cfg, suite)
    agent = build_agent(cfg, env, env.device)
    actor = agent.actor.eval()
    n = env.batch_size[0]
    td = env.reset(TensorDict({"start_episode": torch.arange(n).reshape(n, 1)}, [n]))
    with torch.no_grad():
        for _ in range(warmup):
            td = env.step(actor(td.clone()))["next"]
    deciders = {"agent": actor}
    for name in SHIELDS:
        shield_cfg = compose([f"shield={name}"], "train").shield
        shield = shielded(hydra.utils.instantiate(shield_cfg.build), actor, env)

        def decide(td, shield=shield):
            shield.forget()
            return shield(td)

        deciders[f"shield={name}"] = decide
    for name in POLICIES:
        policy_cfg = compose([f"policy={name}"], "evaluate").policy
        deciders[f"policy={name}"] = hydra.utils.instantiate(policy_cfg.build)(guide_dog_env(env))
    return td, deciders


def _timed_ms(decide, td) -> float:
    start = time.perf_counter()
    with torch.no_grad():
        decide(td.clone())
    return (time.perf_counter() - start) * 1000


def measure(suite: str, rounds: int, warmup: int) -> list[dict]:
    """One record per contender and backend: the median decision and its speed-up."""
    built = {backend: _deciders(backend, suite, warmup) for backend in BACKENDS}
    times = {(b, name): [] for b, (_, deciders) in built.items() for name in deciders}
    for td, deciders in built.values():  # the first call compiles numba's kernels
        for decide in deciders.values():
            decide(td.clone())
    for _ in range(rounds):  # interleaved, so a busy spell of the machine hits every row
        for b, (td, deciders) in built.items():
            for name, decide in deciders.items():
                times[(b, name)].append(_timed_ms(decide, td))
    worlds = next(iter(built.values()))[0].batch_size[0]
    records = []
    for (backend, name), samples in times.items():
        median = statistics.median(samples)
        reference = statistics.median(times[("torch", name)])
        records.append(
            {"suite": suite, "worlds": worlds, "contender": name, "backend": backend,
             "rounds": rounds, "warmup_steps": warmup, "ms_per_decision": median,
             "speedup_over_torch": reference / median}
        )  # fmt: skip
    return records


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--json", type=Path)
    parser.add_argument("--suite", default="junction-v1", help="a shipped crowd suite's name")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--warmup", type=int, default=8, help="agent steps before the timing")
    args = parser.parse_args(argv)
    if args.rounds < 1 or args.warmup < 0:
        parser.error("--rounds must be >= 1 and --warmup >= 0")
    records = measure(args.suite, args.rounds, args.warmup)
    print(f"{'contender':<24} {'backend':<7} {'ms/decision':>11} {'x torch':>8}")
    for row in records:
        print(
            f"{row['contender']:<24} {row['backend']:<7} {row['ms_per_decision']:>11.1f} "
            f"{row['speedup_over_torch']:>8.2f}"
        )
    if args.json:
        write_records(args.json, records)
    return records


if __name__ == "__main__":
    main()
