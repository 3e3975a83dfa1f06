"""Milliseconds per learner update of the default agent: eager, fused Adam, compiled loss, both.

    python benchmarks/learner.py --json outputs/bench/learner.json
    python benchmarks/learner.py --observation frames --json outputs/bench/learner_frames.json

One update is what ``gdrl.train`` does per gradient step: sample 256 transitions, ``DQNLoss``
(double DQN, Huber, 3-step targets), backward, gradient clipping, Adam, soft target update. The
buffer is filled first with 20 batches of the default env (64 worlds x 16 steps) collected by the
untrained actor. The variants run in interleaved rounds (``--rounds``, each ``--updates``
updates), and the table gives the median round.

With ``--observation frames`` the agent is the paper's D3QN on 4 x 64 x 64 frames, and the
variants are the CNN's: eager, channels_last, the bf16 conv trunk (autocast, oneDNN on AMX), the
default (fused Adam and the compiled loss), and all together. Each row also gives the FLOPs of
an update (``torch.utils.flop_counter``: the online network's forward and backward, the target's
forward), the rate they are done at, and that rate's share of the machine's GEMM rate measured in
the same run (a float32 and a bf16 2048 x 2048 matmul): the FLOP bound is the update's FLOPs at
that rate.

The bf16 variants run only where the CPU has bf16 kernels (``--bf16 auto``, oneDNN's own query,
:func:`gdrl.models.bf16_is_fast`): elsewhere oneDNN emulates bf16 at several times float32's
cost (``benchmarks/trunk_dtype.py``), and those variants alone would take most of the run.
``--bf16 on`` times them anyway, ``off`` never.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import torch
from _records import write_records  # benchmarks/ is on sys.path when run as a script
from _train import train_config
from omegaconf import OmegaConf
from torchrl.collectors import Collector
from torchrl.data.postprocs import MultiStep

from gdrl.agent import build_agent
from gdrl.envs.factory import make_env
from gdrl.models import bf16_is_fast

VARIANTS = ("eager", "fused Adam", "compiled loss", "fused Adam + compiled loss")
FRAME_VARIANTS = (
    "eager",
    "channels_last",
    "bf16 trunk",
    "fused Adam + compiled loss",
    "channels_last + fused Adam + compiled loss (the default)",
    "bf16 trunk + channels_last + fused Adam + compiled loss",
)


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--json", type=Path)
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--updates", type=int, default=32, help="updates per timed round")
    parser.add_argument("--observation", choices=["vector", "frames"], default="vector")
    parser.add_argument(
        "--bf16", choices=["auto", "on", "off"], default="auto", help="time the bf16 variants"
    )
    args = parser.parse_args(argv)
    if args.rounds < 1 or args.updates < 1:
        parser.error("--rounds and --updates must be >= 1")
    names = variant_names(args.observation, args.bf16)
    cfg = train_config(args.observation)
    filler = _filled_agent(cfg)
    steps = {name: _variant(cfg, filler, name) for name in names}
    times = {name: [] for name in names}
    for _ in range(args.rounds):
        for name, step in steps.items():
            start = time.perf_counter()
            for _ in range(args.updates):
                step()
            times[name].append((time.perf_counter() - start) / args.updates * 1000)
    flops = _update_flops(cfg, filler.env)
    dtypes = (
        (torch.float32, torch.bfloat16) if any("bf16" in n for n in names) else (torch.float32,)
    )
    peak = {dtype: _gemm_rate(dtype) for dtype in dtypes}
    base = statistics.median(times["eager"])
    records = []
    rates = ", ".join(f"{r / 1e9:.0f} GFLOP/s {str(d)[6:]}" for d, r in peak.items())
    print(
        f"{args.observation} learner, {flops / 1e9:.2f} GFLOP per update; GEMM rate here: {rates}"
    )
    print(f"{'learner':<56} {'ms/update':>10} {'speed-up':>9} {'GFLOP/s':>8} {'of GEMM':>8}")
    for name in names:
        ms = statistics.median(times[name])
        rate = flops / (ms / 1000)
        gemm = peak[torch.bfloat16 if "bf16" in name else torch.float32]
        records.append(
            {
                "variant": name,
                "observation": args.observation,
                "ms_per_update": ms,
                "speedup": base / ms,
                "flops_per_update": flops,
                "flop_rate": rate,
                "gemm_rate": gemm,
                "flop_bound_ms": flops / gemm * 1000,
            }
        )
        print(
            f"{name:<56} {ms:>10.2f} {base / ms:>9.2f} {rate / 1e9:>8.1f} {rate / gemm:>8.1%}",
            flush=True,
        )
    if args.json:
        write_records(args.json, records)
    return records


def variant_names(observation: str, bf16: str = "auto") -> tuple[str, ...]:
    """The variants to time: the vector learner's, or the CNN's with the bf16 ones only where
    ``bf16`` (``auto``: this CPU has bf16 kernels; ``on``; ``off``) says."""
    if bf16 not in ("auto", "on", "off"):
        raise ValueError(f"learner benchmark: bf16 must be auto, on or off, got {bf16!r}")
    if observation == "vector":
        return VARIANTS
    if bf16 == "on" or (bf16 == "auto" and bf16_is_fast("cpu")):
        return FRAME_VARIANTS
    if bf16 == "auto":
        print("no bf16 kernels on this CPU (oneDNN): the bf16 variants are skipped (--bf16 on)")
    return tuple(name for name in FRAME_VARIANTS if "bf16" not in name)


def _filled_agent(cfg):
    """An agent whose buffer holds 20 batches of the env, collected by its untrained actor."""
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
    filler.env = env
    return filler


def _variant(cfg, filler, name):
    """One update of the agent built the way ``name`` says, on ``filler``'s transitions."""
    overrides = {"compile": "compiled" in name}
    if cfg.model.network.get("_target_") == "gdrl.models.D3QN":
        overrides["model"] = {
            "network": {
                "trunk_dtype": "bfloat16" if "bf16" in name else "float32",
                "channels_last": "channels_last" in name,
            }
        }
    agent = build_agent(OmegaConf.merge(cfg, overrides), filler.env, "cpu", fused="fused" in name)
    agent.buffer = filler.buffer  # every variant samples the same transitions

    def step():
        agent.update(agent.buffer.sample())

    for _ in range(10):  # warm-up, and compilation
        step()
    return step


def _update_flops(cfg, env) -> int:
    """The FLOPs of one update's network work on a plain copy of the network (the counter cannot
    walk TensorDict modules): the online network's forward and backward on the batch, and two
    forwards without gradients (double DQN's online choice and the target's value at the next
    observations)."""
    from hydra.utils import instantiate
    from torch.utils.flop_counter import FlopCounterMode

    from gdrl.agent import observation_key

    network = instantiate(cfg.model.network, num_actions=env.action_spec.space.n)
    sample = env.reset()[observation_key(env)][:1]
    batch = sample.expand(int(cfg.algo.batch_size), *sample.shape[1:]).clone()
    network(batch)  # lazy layers take their shapes
    with FlopCounterMode(display=False) as counter:
        network(batch).sum().backward()
        with torch.no_grad():
            network(batch)
            network(batch)
    return counter.get_total_flops()


def _gemm_rate(dtype, n: int = 2048, repeats: int = 10) -> float:
    """FLOP/s of an ``n x n`` matmul in ``dtype``: the machine's practical peak (median)."""
    a, b = torch.randn(n, n, dtype=dtype), torch.randn(n, n, dtype=dtype)
    a @ b
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        a @ b
        rates.append(2 * n**3 / (time.perf_counter() - start))
    return statistics.median(rates)


if __name__ == "__main__":
    main()
