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

import torch
from _records import write_records  # benchmarks/ is on sys.path when run as a script
from _train import train_config
from hydra.utils import instantiate
from torchrl.collectors import Collector
from torchrl.data.postprocs import MultiStep

from gdrl.agent import (
    loss_keys,
    make_loss,
    make_qvalue_actor,
    make_replay_buffer,
    make_target_updater,
    observation_key,
)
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

    def agent():
        network = instantiate(cfg.model.network, num_actions=env.action_spec.space.n)
        actor = make_qvalue_actor(network, env, observation_key(env), "cpu")
        loss = make_loss(
            actor, gamma=algo.gamma, loss_function=algo.loss_function, double_dqn=algo.double_dqn
        )
        return actor, loss

    actor, loss = agent()
    buffer, to_store = make_replay_buffer(
        env, size=int(algo.buffer_size), batch_size=int(algo.batch_size), keys=loss_keys(loss)
    )
    collector = Collector(
        env,
        actor,
        frames_per_batch=int(algo.frames_per_batch),
        total_frames=int(algo.frames_per_batch) * 20,
        postproc=MultiStep(gamma=algo.gamma, n_steps=int(algo.n_steps)),
    )
    for data in collector:
        buffer.extend(to_store(data))
    collector.shutdown()

    def variant(name):
        _, loss = agent()
        optimizer = torch.optim.Adam(loss.parameters(), lr=algo.lr, fused="fused" in name or None)
        target = make_target_updater(loss, algo.target_update)
        update = torch.compile(loss) if "compiled" in name else loss

        def step():
            out = update(buffer.sample())
            optimizer.zero_grad(set_to_none=True)
            out["loss"].backward()
            torch.nn.utils.clip_grad_norm_(loss.parameters(), algo.max_grad_norm)
            optimizer.step()
            target.step()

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
