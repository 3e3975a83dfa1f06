"""World-steps per second of GuideDogEnv with random actions, for several batch sizes.

    python benchmarks/env_throughput.py --json outputs/bench/env_throughput.json
    python benchmarks/env_throughput.py --observation vector --batch-sizes 1024 --compile
    python benchmarks/env_throughput.py --observation vector --batch-sizes 1024 --pedestrians 0 8
    python benchmarks/env_throughput.py --backends auto torch   # numba's kernels vs tensor code
    python benchmarks/env_throughput.py --observation vector --batch-sizes 1024 --pedestrians 0 8 \
        --models social_force hfv powerlaw orca                 # the crowd models' costs

Each record is ``{"observation", "batch_size", "world_steps_per_s", ...}``; the rate is the median
over ``--repeats`` timed blocks of ``--steps`` steps (``step_and_maybe_reset``, so finished worlds
reset as in training). Frames are timed with the ``CatFrames`` stack of ``make_env``. With
``--pedestrians 0 8`` each batch size is measured static and with 8 pedestrians per world, and
the table gives the ratio to the static world. With ``--backends auto torch`` each setting is
measured with the fused kernels (``env.backend=auto``) and with the tensor reference, and the
table gives the kernels' speed-up. With ``--models`` each pedestrian count is measured with each
crowd model (``env.pedestrians.model``). The settings of a batch size take their timed blocks in turn
(in reverse order every other repeat), so each repeat meets the machine in about the same state;
a ratio is the median of the repeats' ratios.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import torch
from _records import write_records  # benchmarks/ is on sys.path when run as a script

import gdrl
from gdrl.sim.crowd import MODELS


class Stepper:
    """``batch`` worlds of ``observation`` stepped with random actions; :meth:`block` times
    ``steps`` of them (``env_kwargs``: further ``GuideDogEnv`` keywords)."""

    def __init__(self, observation, batch, *, device, compile, beams, **env_kwargs):
        env_kwargs.setdefault("pool_size", 64)
        self.env = gdrl.make_env(
            batch_size=[batch],
            observation=observation,
            device=device,
            lidar={"beams": beams, "compile": compile},
            **env_kwargs,
        )
        self.base = self.env.base_env if hasattr(self.env, "base_env") else self.env
        self.td = self.env.reset()
        self.generator = torch.Generator(device=device).manual_seed(0)
        self.batch, self.device = batch, device
        self.record = {
            "observation": observation,
            "batch_size": batch,
            "beams": beams,
            "compile": compile,
            "device": device,
            "pedestrians": int(env_kwargs.get("pedestrians", {}).get("count", 0)),
            "model": env_kwargs.get("pedestrians", {}).get("model", "social_force"),
            "backend": env_kwargs.get("backend", "auto"),
        }

    def run(self, n: int) -> None:
        for _ in range(n):
            self.td["action"] = torch.randint(
                self.base.n_actions, (self.batch,), generator=self.generator, device=self.device
            )
            _, self.td = self.env.step_and_maybe_reset(self.td)
        if self.device.startswith("cuda"):
            torch.cuda.synchronize()

    def block(self, steps: int) -> float:
        """World-steps/s over ``steps`` steps."""
        start = time.perf_counter()
        self.run(steps)
        return steps * self.batch / (time.perf_counter() - start)


def _summary(stepper: Stepper, rates: list[float]) -> dict:
    return {
        **stepper.record,
        "world_steps_per_s": statistics.median(rates),
        "min": min(rates),
        "max": max(rates),
    }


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
    stepper = Stepper(observation, batch, device=device, compile=compile, beams=beams, **env_kwargs)
    stepper.run(max(3, steps // 4))  # warm-up (and compilation)
    return _summary(stepper, [stepper.block(steps) for _ in range(repeats)])


def measure_side_by_side(observation: str, batch: int, settings: list[dict], **kw) -> list[dict]:
    """:func:`measure` for each of ``settings`` (``GuideDogEnv`` keywords), their timed blocks
    interleaved, so that every repeat meets the machine in the same state. Each record's
    ``ratios`` are its rate over the first setting's, repeat by repeat."""
    steps, repeats = kw.pop("steps"), kw.pop("repeats")
    steppers = [Stepper(observation, batch, **kw, **setting) for setting in settings]
    for stepper in steppers:
        stepper.run(max(3, steps // 4))  # warm-up (and compilation)
    rates = [[] for _ in steppers]
    for repeat in range(repeats):
        pairs = list(zip(steppers, rates, strict=True))
        for stepper, kept in (
            pairs if repeat % 2 == 0 else reversed(pairs)
        ):  # no setting always first
            kept.append(stepper.block(steps))
    records = [_summary(stepper, kept) for stepper, kept in zip(steppers, rates, strict=True)]
    for rec, kept in zip(records, rates, strict=True):
        rec["ratios"] = [a / b for a, b in zip(kept, rates[0], strict=True)]
    return records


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
    parser.add_argument(
        "--models",
        nargs="+",
        default=["social_force"],
        choices=MODELS,
        help="env.pedestrians.model values, measured side by side where pedestrians walk",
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
            groups = [(c, m) for c in args.pedestrians for m in (args.models if c else [None])]
            settings = [
                {"pedestrians": {"count": count, **({"model": m} if m else {})}, "backend": b}
                for count, m in groups
                for b in args.backends
            ]
            recs = measure_side_by_side(
                kind,
                batch,
                settings,
                steps=args.steps,
                repeats=args.repeats,
                device=args.device,
                compile=args.compile,
                beams=args.beams,
            )
            _compare(recs, args.backends)
            records.extend(recs)
            for k, (count, _) in enumerate(groups):
                group = recs[k * len(args.backends) : (k + 1) * len(args.backends)]
                _print(kind, batch, count, group)
    if args.json:
        write_records(args.json, records)
    return records


def _compare(recs: list[dict], backends: list[str]) -> None:
    """Adds each record's ``vs_static`` (against the same backend without pedestrians, when
    measured) and ``vs_<backend>`` (the first backend against the others at its count): medians
    of the repeat-by-repeat ratios."""

    def ratio(a: dict, b: dict) -> float:
        return statistics.median(x / y for x, y in zip(a["ratios"], b["ratios"], strict=True))

    width = len(backends)
    static = {r["backend"]: r for r in recs if r["pedestrians"] == 0}
    for i, rec in enumerate(recs):
        base = static.get(rec["backend"])
        if base is not None and rec is not base:
            rec["vs_static"] = ratio(rec, base)
        if i % width == 0:
            for other in recs[i + 1 : i + width]:
                rec[f"vs_{other['backend']}"] = ratio(rec, other)


def _print(kind: str, batch: int, count: int, recs: list[dict]) -> None:
    for i, rec in enumerate(recs):
        notes = f"  {count} pedestrians ({rec['model']})" if count else ""
        if i == 0 and "vs_static" in rec:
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
