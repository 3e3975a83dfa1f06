"""Seconds per forward and backward of the D3QN (Table 2) on one learner batch of frame stacks:
the conv trunk in float32 against bf16 autocast, and what ``trunk_dtype=auto`` picks here.

    python benchmarks/trunk_dtype.py --json outputs/bench/trunk_dtype.json

The two take their timed passes in turn, ``--rounds`` of each on ``--batch`` random uint8
stacks (4 x 64 x 64), after one untimed pass each; the table gives each one's median and the
median of the rounds' ratios. Where oneDNN has no bf16 kernels (no AVX-512 BF16 or AMX) it
emulates them, and the bf16 trunk is the slower one: ``auto`` then keeps float32.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import torch
from _records import write_records  # benchmarks/ is on sys.path when run as a script

from gdrl.models import D3QN, bf16_is_fast


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--json", type=Path)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--batch", type=int, default=256, help="stacks per pass (algo.batch_size)")
    args = parser.parse_args(argv)
    if args.rounds < 1 or args.batch < 1:
        parser.error("--rounds and --batch must be >= 1")
    torch.manual_seed(0)
    frames = torch.randint(0, 256, (args.batch, 4, 64, 64), dtype=torch.uint8)
    nets = {dtype: D3QN(5, trunk_dtype=dtype) for dtype in ("float32", "bfloat16")}
    seconds = {dtype: [] for dtype in nets}
    for round_ in range(args.rounds + 1):  # round 0 warms each one up, untimed
        for dtype, net in nets.items():
            began = time.perf_counter()
            net(frames).sum().backward()
            if round_:
                seconds[dtype].append(time.perf_counter() - began)
    ratios = [b / f for f, b in zip(seconds["float32"], seconds["bfloat16"], strict=True)]
    record = {
        "batch": args.batch,
        "float32_s": statistics.median(seconds["float32"]),
        "bfloat16_s": statistics.median(seconds["bfloat16"]),
        "bf16_over_fp32": statistics.median(ratios),
        "auto_picks": "bfloat16" if bf16_is_fast("cpu") else "float32",
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
    }
    print(
        f"forward + backward of {args.batch} stacks, median of {args.rounds}: float32 "
        f"{record['float32_s']:.3f} s, bf16 trunk {record['bfloat16_s']:.3f} s "
        f"({record['bf16_over_fp32']:.2f}x); {record['cpu_capability']}: auto picks "
        f"{record['auto_picks']}"
    )
    if args.json:
        write_records(args.json, [record])
    return [record]


if __name__ == "__main__":
    main()
