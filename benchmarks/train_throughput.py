"""Frames/s of gdrl's training loop and where its time goes, on the default config.

    python benchmarks/train_throughput.py --json outputs/bench/train_throughput.json
    python benchmarks/train_throughput.py --observation frames --frames 8192
    python benchmarks/train_throughput.py -- compile=true algo.num_updates=16   # Hydra overrides

It runs ``gdrl.train.train`` itself (``conf/train.yaml``: 64 worlds, 1024 frames per batch, 32
updates of 256, 3-step targets) for ``--frames`` frames, ``--repeats`` times, and reports the
median frames/s of the loop and the shares the loop measures (``time_share`` in ``eval.json``):

* ``env``: the simulator's own steps and resets (TorchRL's ``Timer`` transform);
* ``policy``: the rest of collection: Q-network inference, exploration, the collector and its
  transforms (``RewardSum``, ``MultiStep``);
* ``replay``: buffer extend and sample;
* ``learner``: loss, backward, gradient clipping, optimiser and target update;
* ``other``: metrics, logging, evaluations and checkpoints during training.
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

from _records import write_records  # benchmarks/ is on sys.path when run as a script
from _train import run_gdrl, train_config

SHARES = ("env", "policy", "replay", "learner", "other")


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--json", type=Path)
    parser.add_argument("--observation", choices=["vector", "frames", "both"], default="vector")
    parser.add_argument("--frames", type=int, default=102_400, help="frames per timed run")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--label", default="", help="a name for this configuration in the JSON")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides of conf/train.yaml")
    args = parser.parse_args(argv)
    if args.frames < 4096:
        parser.error(f"--frames must be >= 4096 (past the 2048 random frames), got {args.frames}")
    if args.repeats < 1:
        parser.error(f"--repeats must be >= 1, got {args.repeats}")
    kinds = ["vector", "frames"] if args.observation == "both" else [args.observation]
    records = []
    print(f"{'observation':>11} {'frames/s':>9} " + " ".join(f"{s:>7}" for s in SHARES))
    for kind in kinds:
        runs = [
            run_gdrl(train_config(kind, args.frames, overrides=args.overrides))
            for _ in range(args.repeats)
        ]
        rates = [r["frames_per_s"] for r in runs]
        best = sorted(runs, key=lambda r: r["frames_per_s"])[len(runs) // 2]  # the median run
        rec = {
            "observation": kind,
            "label": args.label,
            "overrides": args.overrides,
            "frames": best["frames"],
            "frames_per_s": statistics.median(rates),
            "min": min(rates),
            "max": max(rates),
            "share": best["time_share"],
            "seconds": best["time_s"],
        }
        records.append(rec)
        print(
            f"{kind:>11} {rec['frames_per_s']:>9,.0f} "
            + " ".join(f"{rec['share'].get(s, 0):>7.1%}" for s in SHARES),
            flush=True,
        )
    if args.json:
        write_records(args.json, records)
    return records


if __name__ == "__main__":
    main()
