"""The env and training benchmarks on CUDA, when there is a GPU; says so and exits 0 when not.

    python benchmarks/gpu.py --json outputs/bench/gpu.json

* env: world-steps/s of the batched ``GuideDogEnv`` on the GPU, vector (B = 1024 ... 16384) and
  frames (B = 256 ... 4096), as a user builds it (the LiDAR kernel of ``gdrl.sim.kernels`` where
  ``numba-cuda`` is installed, the ``gpu`` extra) and on the tensor reference
  (``env.backend=torch``), eager and with its march compiled, with the CPU at B = 1024 (vector)
  and 256 (frames) in the same run for the ratio;
* training: ``gdrl.train.train`` frames/s at the default config with ``device=cuda``, vector
  (``--train-frames`` frames) and, with ``--frames-training``, the paper's CNN on frames.

Every record carries the card's name (``torch.cuda.get_device_name``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch
from _records import write_records  # benchmarks/ is on sys.path when run as a script


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--json", type=Path)
    parser.add_argument("--train-frames", type=int, default=102_400)
    parser.add_argument("--frames-training", action="store_true", help="also train the CNN")
    parser.add_argument("--no-compile", action="store_true", help="skip the compiled env rows")
    args = parser.parse_args(argv)
    if args.train_frames < 4096:
        parser.error(f"--train-frames must be >= 4096, got {args.train_frames}")
    if not torch.cuda.is_available():
        print("gpu.py: no CUDA device here; nothing to measure (skipped).")
        return []
    from _train import run_gdrl, train_config
    from env_throughput import measure

    card = torch.cuda.get_device_name()
    print(f"gpu.py on {card}")
    records = []
    torch.set_grad_enabled(False)
    from gdrl.sim import kernels

    kernel = kernels.available("cuda")
    print(f"the LiDAR kernel on CUDA: {'yes' if kernel else 'no (pip install gdrl[gpu])'}")
    rows = [("cpu", "vector", 1024, False, "auto"), ("cpu", "frames", 256, False, "auto")]
    rows += [("cuda", "vector", b, False, "auto") for b in (1024, 4096, 16384)]
    rows += [("cuda", "frames", b, False, "auto") for b in (256, 1024, 4096)]
    rows += [("cuda", "vector", 16384, False, "torch"), ("cuda", "frames", 4096, False, "torch")]
    if not args.no_compile:
        rows += [("cuda", "vector", 16384, True, "torch"), ("cuda", "frames", 4096, True, "torch")]
    for device, observation, batch, compiled, backend in rows:
        rec = measure(
            observation,
            batch,
            steps=30,
            repeats=5,
            device=device,
            compile=compiled,
            beams=64,
            backend=backend,
        )
        rec.update(card=card, benchmark="env", cuda_kernel=kernel)
        records.append(rec)
        print(
            f"env  {device:>4} {observation:>6} B={batch:>5} backend={backend:>5} "
            f"compile={compiled!s:>5} {rec['world_steps_per_s']:>12,.0f} world-steps/s",
            flush=True,
        )
    torch.set_grad_enabled(True)
    kinds = ["vector"] + (["frames"] if args.frames_training else [])
    for observation in kinds:
        frames = args.train_frames if observation == "vector" else args.train_frames // 4
        cfg = train_config(observation, frames, overrides=["device=cuda"])
        rec = run_gdrl(cfg)
        rec.update(card=card, benchmark="train", observation=observation, device="cuda")
        records.append(rec)
        print(
            f"train cuda {observation:>6} {rec['frames_per_s']:>10,.0f} frames/s, shares "
            + ", ".join(f"{k} {v:.0%}" for k, v in rec["time_share"].items()),
            flush=True,
        )
    if args.json:
        write_records(args.json, records)
    return records


if __name__ == "__main__":
    main(sys.argv[1:])
