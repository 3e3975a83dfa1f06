"""World-steps per second of GuideDogEnv with random actions, for several batch sizes.

    python benchmarks/env_throughput.py --json outputs/bench/env_throughput.json
    python benchmarks/env_throughput.py --observation vector --batch-sizes 1024 --compile
    python benchmarks/env_throughput.py --observation vector --batch-sizes 1024 --pedestrians 0 8
    python benchmarks/env_throughput.py --backends auto torch   # numba's kernels vs tensor code

Each record is ``{"observation", "batch_size", "world_steps_per_s", ...}``; the rate is the median
over ``--repeats`` timed blocks of ``--steps`` steps (``step_and_maybe_reset``, so finished worlds
reset as in training). Frames are timed with the ``CatFrames`` stack of ``make_env``. With
``--pedestrians 0 8`` each batch size is measured static and with 8 pedestrians per world, one
after the other, and the table gives the ratio to the static world. With ``--backends auto
torch`` each setting is measured with the fused kernels (``env.backend=auto``) and with the
tensor reference, one after the other, and the table gives the kernels' speed-up.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import torch
from _records import write_records  # benchmarks/ is on sys.path when run as a script

import gdrl


def measure(
    observation: str,
    batch: int,
    *,
    steps: int,
    repeats: int,
    device: str,
    compile: bool,
    beams: int,
    **env_kwargs,
) -> dict:
    """World-steps/s of ``batch`` worlds (``env_kwargs``: further ``GuideDogEnv`` keywords)."""
    env_kwargs.setdefault("pool_size", 64)
    env = gdrl.make_env(
        batch_size=[batch],
        observation=observation,
        device=device,
        lidar={"beams": beams, "compile": compile},
        **env_kwargs,
    )
    base = env.base_env if hasattr(env, "base_env") else env
    td = env.reset()
    generator = torch.Generator(device=device).manual_seed(0)

    def run(n):
        nonlocal td
        for _ in range(n):
            td["action"] = torch.randint(
                base.n_actions, (batch,), generator=generator, device=device
            )
            _, td = env.step_and_maybe_reset(td)
        if device.startswith("cuda"):
            torch.cuda.synchronize()

    run(max(3, steps // 4))  # warm-up (and compilation)
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        run(steps)
        rates.append(steps * batch / (time.perf_counter() - start))
    return {
        "observation": observation,
        "batch_size": batch,
        "world_steps_per_s": statistics.median(rates),
        "min": min(rates),
        "max": max(rates),
        "beams": beams,
        "compile": compile,
        "device": device,
        "pedestrians": int(env_kwargs.get("pedestrians", {}).get("count", 0)),
        "backend": env_kwargs.get("backend", "auto"),
    }


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--json", type=Path, help="write the records here")
    parser.add_argument("--observation", choices=["vector", "frames", "both"], default="both")
    parser.add_argument(
        "--batch-sizes",
        type=int,
        nargs="+",
        help="default: 1 16 64 256 1024 (vector), 1 16 64 256 (frames)",
    )
    parser.add_argument("--steps", type=int, default=50, help="steps per timed block")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--beams", type=int, default=64)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--compile", action="store_true", help="torch.compile the LiDAR ray march")
    parser.add_argument(
        "--pedestrians", type=int, nargs="+", default=[0], help="pedestrians per world"
    )
    parser.add_argument(
        "--backends",
        nargs="+",
        default=["auto"],
        choices=["auto", "kernel", "torch"],
        help="env.backend values, measured side by side (the first is the one compared)",
    )
    args = parser.parse_args(argv)
    if min(args.pedestrians) < 0:
        parser.error("--pedestrians must all be >= 0")
    if args.steps < 1 or args.repeats < 1:
        parser.error("--steps and --repeats must be >= 1")
    if args.beams < 1:
        parser.error("--beams must be >= 1")
    if args.batch_sizes and min(args.batch_sizes) < 1:
        parser.error("--batch-sizes must all be >= 1")
    if args.device.startswith("cuda") and not torch.cuda.is_available():
        parser.error("--device cuda, but CUDA is not available here")
    torch.set_grad_enabled(False)
    kinds = ["vector", "frames"] if args.observation == "both" else [args.observation]
    records = []
    print(f"{'observation':>11} {'B':>6} {'backend':>8} {'world-steps/s':>14} {'(min..max)':>22}")
    for kind in kinds:
        sizes = args.batch_sizes or (
            [1, 16, 64, 256, 1024] if kind == "vector" else [1, 16, 64, 256]
        )
        for batch in sizes:
            static = None
            for count in args.pedestrians:  # side by side, so the ratio shares the machine's state
                recs = [
                    measure(
                        kind,
                        batch,
                        steps=args.steps,
                        repeats=args.repeats,
                        device=args.device,
                        compile=args.compile,
                        beams=args.beams,
                        pedestrians={"count": count},
                        backend=backend,
                    )
                    for backend in args.backends
                ]
                rec = recs[0]
                for other in recs[1:]:
                    rec[f"vs_{other['backend']}"] = (
                        rec["world_steps_per_s"] / other["world_steps_per_s"]
                    )
                static = rec["world_steps_per_s"] if count == 0 else static
                if static is not None:
                    rec["vs_static"] = rec["world_steps_per_s"] / static
                records.extend(recs)
                _print(kind, batch, count, recs, static)
    if args.json:
        write_records(args.json, records)
    return records


def _print(kind: str, batch: int, count: int, recs: list[dict], static) -> None:
    for i, rec in enumerate(recs):
        notes = f"  {count} pedestrians" if count else ""
        if i == 0 and count and static:
            notes += f"  x{rec['vs_static']:.2f} of static"
        if i == 0 and len(recs) > 1:
            for other in recs[1:]:
                name = other["backend"]
                notes += f"  x{rec['vs_' + name]:.2f} vs {name}"
        print(
            f"{kind:>11} {batch:>6} {rec['backend']:>8} {rec['world_steps_per_s']:>14,.0f} "
            f"({rec['min']:>9,.0f}..{rec['max']:>9,.0f}){notes}",
            flush=True,
        )


if __name__ == "__main__":
    main()
