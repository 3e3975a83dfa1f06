"""One decision of an exported policy on the robot's side: ``gdrl.deploy`` with onnxruntime.

    python benchmarks/deploy.py --json outputs/bench/deploy.json

It trains a seconds-long run of each agent (``debug=tiny``: the network of ``make train``, and
the paper's CNN on frames, ``experiment=paper``), exports it to ONNX (``gdrl.export``) and times,
in interleaved rounds, the median of one decision (batch 1):

* ``act``: the whole runtime step for the vector agent: a 360-ray LaserScan resampled to the
  policy's beams, the observation built, the network run, the command computed;
* ``onnx``: the network alone in onnxruntime (one thread), vector and frames;
* ``torch``: the same greedy actor in eager torch (the machine's threads), for the ratio.
"""

from __future__ import annotations

import argparse
import math
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from _records import write_records  # benchmarks/ is on sys.path when run as a script
from _train import CONF
from hydra import compose, initialize_config_dir

AGENTS = {"vector": ["debug=tiny"], "frames": ["debug=tiny", "experiment=paper"]}


def _exported(name: str, folder: Path):
    from gdrl.export import export_policy
    from gdrl.loading import load_trained
    from gdrl.train import train

    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose(config_name="train", overrides=[*AGENTS[name], "algo.total_frames=512"])
    train(cfg, folder / name)
    checkpoint = folder / name / "checkpoint.pt"
    return load_trained(checkpoint), export_policy(checkpoint, folder / f"{name}.onnx")


def _median_ms(fn, repeats: int) -> float:
    fn()  # warm
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append((time.perf_counter() - start) * 1000)
    return statistics.median(times)


def _measure(name: str, folder: Path, rounds: int, repeats: int) -> dict:
    from gdrl.deploy import GuidePolicy

    trained, path = _exported(name, folder)
    policy = GuidePolicy(path)
    key = trained.actor.in_keys[0]
    td = trained.env.reset()
    obs = td[key]
    scan = np.full(360, 3.0)

    def act():
        policy.act(
            scan,
            angle_min=-math.pi,
            angle_increment=math.radians(1.0),
            hitch_angle=0.1,
            speed=0.2,
            turn_rate=0.0,
            targets=[2.0, 0.5],
        )

    def actor():
        with torch.no_grad():
            trained.actor(td.clone())

    cases = {"onnx": lambda: policy.q_values(obs.numpy()), "torch": actor}
    if name == "vector":
        cases["act"] = act
    samples = {k: [] for k in cases}
    for _ in range(rounds):  # interleaved, so a busy spell of the machine hits every case
        for k, fn in cases.items():
            samples[k].append(_median_ms(fn, repeats))
    row = {"agent": name, **{f"{k}_ms": statistics.median(v) for k, v in samples.items()}}
    row["torch_over_onnx"] = row["torch_ms"] / row["onnx_ms"]
    return row


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--json", type=Path)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=200)
    parser.add_argument("--agents", nargs="+", default=list(AGENTS), choices=AGENTS)
    args = parser.parse_args(argv)
    if args.rounds < 1 or args.repeats < 1:
        parser.error("--rounds and --repeats must be >= 1")
    records = []
    print(f"{'agent':<8} {'act ms':>8} {'onnx ms':>8} {'torch ms':>9} {'torch/onnx':>10}")
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.agents:
            row = _measure(name, Path(tmp), args.rounds, args.repeats)
            records.append(row)
            act = f"{row['act_ms']:.3f}" if "act_ms" in row else "-"
            print(
                f"{name:<8} {act:>8} {row['onnx_ms']:>8.3f} {row['torch_ms']:>9.3f} "
                f"{row['torch_over_onnx']:>10.1f}",
                flush=True,
            )
    if args.json:
        write_records(args.json, records)
    return records


if __name__ == "__main__":
    main()
