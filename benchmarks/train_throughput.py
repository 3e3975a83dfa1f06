"""Frames per second of the full training loop (collect + store + update) and where the time goes.

    python benchmarks/train_throughput.py --json outputs/bench/train_throughput.json

For each observation kind it builds what ``gdrl.train`` builds from ``conf/train.yaml``:

* the env and the network (``dueling_mlp`` for vector, the paper's ``d3qn`` for frames);
* TorchRL's ``Collector``, the replay buffer, and ``DQNLoss`` with a soft target.

It then runs ``--iterations`` collection batches with ``--updates`` gradient steps each. It
reports frames/s and the share of time spent in collection (env stepping plus policy inference),
in the buffer (extend and sample), and in the learner (loss, backward, optimiser and target).
The replay ratio, transitions sampled per frame collected, is ``updates * batch / frames_per_batch``.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import torch
from _records import write_records  # benchmarks/ is on sys.path when run as a script
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate
from torchrl.collectors import Collector

from gdrl.agent import (
    make_exploration,
    make_loss,
    make_qvalue_actor,
    make_replay_buffer,
    make_target_updater,
    observation_key,
)
from gdrl.envs.factory import make_env

CONF = str(Path(__file__).resolve().parents[1] / "conf")


def measure(
    observation: str,
    *,
    worlds: int,
    frames_per_batch: int,
    updates: int,
    batch: int,
    iterations: int,
    warmup: int,
) -> dict:
    overrides = [f"env.batch_size=[{worlds}]", f"env.observation={observation}", "env.pool_size=64"]
    if observation == "frames":
        overrides.append("model=d3qn")
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose(config_name="train", overrides=overrides)
    env = make_env(cfg)
    network = instantiate(cfg.model.network, num_actions=env.action_spec.space.n)
    actor = make_qvalue_actor(network, env, observation_key(env), "cpu")
    policy, egreedy = make_exploration(actor, env, cfg.algo.exploration, "cpu")
    loss = make_loss(actor, gamma=0.99, loss_function="smooth_l1", double_dqn=True)
    target = make_target_updater(loss, {"kind": "soft", "tau": 0.01})
    optimizer = torch.optim.Adam(loss.parameters(), lr=1e-4)
    buffer, to_store = make_replay_buffer(env, size=100_000, batch_size=batch)
    collector = Collector(
        env,
        policy,
        frames_per_batch=frames_per_batch,
        total_frames=-1,
        auto_register_policy_transforms=True,
    )
    times = {"collect": [], "buffer": [], "learner": []}
    frames = []
    tick = time.perf_counter()
    for i, data in enumerate(collector):
        collected = time.perf_counter()
        buffer.extend(to_store(data))
        extend_time = time.perf_counter() - collected
        sample_time = 0.0
        learn_time = 0.0
        for _ in range(updates):
            t0 = time.perf_counter()
            sample = buffer.sample()
            t1 = time.perf_counter()
            out = loss(sample)
            optimizer.zero_grad(set_to_none=True)
            out["loss"].backward()
            optimizer.step()
            target.step()
            t2 = time.perf_counter()
            sample_time += t1 - t0
            learn_time += t2 - t1
        egreedy.step(data.numel())
        if i >= warmup:
            times["collect"].append(collected - tick)
            times["buffer"].append(extend_time + sample_time)
            times["learner"].append(learn_time)
            frames.append(data.numel())
        if i + 1 >= warmup + iterations:
            break
        tick = time.perf_counter()
    collector.shutdown()
    totals = {k: sum(v) for k, v in times.items()}
    elapsed = sum(totals.values())
    per_iteration = [sum(parts) for parts in zip(*times.values(), strict=True)]
    return {
        "observation": observation,
        "worlds": worlds,
        "frames_per_batch": frames_per_batch,
        "updates_per_batch": updates,
        "batch_size": batch,
        "replay_ratio": updates * batch / frames_per_batch,
        "frames_per_s": sum(frames) / elapsed,
        "median_iteration_s": statistics.median(per_iteration),
        "share": {k: v / elapsed for k, v in totals.items()},
    }


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--json", type=Path)
    parser.add_argument("--observation", choices=["vector", "frames", "both"], default="both")
    parser.add_argument("--worlds", type=int, default=64, help="env.batch_size")
    parser.add_argument("--frames-per-batch", type=int, default=1024)
    parser.add_argument("--updates", type=int, default=8, help="gradient steps per batch")
    parser.add_argument("--batch", type=int, default=256, help="transitions per gradient step")
    parser.add_argument("--iterations", type=int, default=10)
    parser.add_argument("--warmup", type=int, default=2)
    args = parser.parse_args(argv)
    for name in ("worlds", "frames_per_batch", "batch", "iterations"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be >= 1")
    if args.updates < 0 or args.warmup < 0:
        parser.error("--updates and --warmup must be >= 0")
    if args.frames_per_batch % args.worlds:
        parser.error("--frames-per-batch must be a multiple of --worlds")
    kinds = ["vector", "frames"] if args.observation == "both" else [args.observation]
    records = []
    print(
        f"{'observation':>11} {'frames/s':>10} {'replay':>7} {'collect':>8} {'buffer':>7} {'learner':>8}"
    )
    for kind in kinds:
        r = measure(
            kind,
            worlds=args.worlds,
            frames_per_batch=args.frames_per_batch,
            updates=args.updates,
            batch=args.batch,
            iterations=args.iterations,
            warmup=args.warmup,
        )
        records.append(r)
        s = r["share"]
        print(
            f"{kind:>11} {r['frames_per_s']:>10,.0f} {r['replay_ratio']:>7.2f} "
            f"{s['collect']:>8.0%} {s['buffer']:>7.0%} {s['learner']:>8.0%}",
            flush=True,
        )
    if args.json:
        write_records(args.json, records)
    return records


if __name__ == "__main__":
    main()
