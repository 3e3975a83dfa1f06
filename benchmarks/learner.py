"""Milliseconds per learner update of the default agent: eager, fused Adam, compiled loss, both.

    python benchmarks/learner.py --json outputs/bench/learner.json

One update is what ``gdrl.train`` does per gradient step: sample 256 transitions, ``DQNLoss``
(double DQN, Huber, 3-step targets), backward, gradient clipping, Adam, soft target update. The
buffer is filled first with 20 batches of the default env (64 worlds x 16 steps) collected by the
untrained actor. The variants run in interleaved rounds (``--rounds``, each ``--updates``
updates), and the table gives the median round.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from _records import write_records  # benchmarks/ is on sys.path when run as a script
from _train import train_config
from omegaconf import OmegaConf
from torchrl.collectors import Collector
from torchrl.data.postprocs import MultiStep

from gdrl.agent import build_agent
from gdrl.envs.factory import make_env

VARIANTS = ("eager", "fused Adam", "compiled loss", "fused Adam + compiled loss")


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--json", type=Path)
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--updates", type=int, default=32, help="updates per timed round")
    args = parser.parse_args(argv)
    if args.rounds < 1 or args.updates < 1:
        parser.error("--rounds and --updates must be >= 1")
    cfg = train_config("vector")
    algo = cfg.algo
    env = make_env(cfg)
    filler = build_agent(cfg, env, "cpu")
    collector = Collector(
        env,
        filler.actor,
        frames_per_batch=int(algo.frames_per_batch),
        total_frames=int(algo.frames_per_batch) * 20,
        postproc=MultiStep(gamma=algo.gamma, n_steps=int(algo.n_steps)),
    )
    for data in collector:
        filler.buffer.extend(filler.to_store(data))
    collector.shutdown()

    def variant(name):
        compiled = OmegaConf.merge(cfg, {"compile": "compiled" in name})
        agent = build_agent(compiled, env, "cpu", fused="fused" in name)
        agent.buffer = filler.buffer  # every variant samples the same transitions

        def step():
            agent.update(agent.buffer.sample())

        for _ in range(10):  # warm-up, and compilation
            step()
        return step

    steps = {name: variant(name) for name in VARIANTS}
    times = {name: [] for name in VARIANTS}
    for _ in range(args.rounds):
        for name, step in steps.items():
            start = time.perf_counter()
            for _ in range(args.updates):
                step()
            times[name].append((time.perf_counter() - start) / args.updates * 1000)
    base = statistics.median(times["eager"])
    records = []
    print(f"{'learner':<28} {'ms/update':>10} {'speed-up':>9}")
    for name in VARIANTS:
        ms = statistics.median(times[name])
        records.append({"variant": name, "ms_per_update": ms, "speedup": base / ms})
        print(f"{name:<28} {ms:>10.2f} {base / ms:>9.2f}", flush=True)
    if args.json:
        write_records(args.json, records)
    return records


if __name__ == "__main__":
    main()
