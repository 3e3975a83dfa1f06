"""gdrl's simulator against highway-env's ``highway-fast-v0``, random actions, in the same run.

    python benchmarks/vs_highway.py --json outputs/bench/vs_highway.json

Rows (world-steps/s, median over ``--repeats`` timed blocks):

* ``highway-fast-v0`` with ``LidarObservation`` (16 cells) and with ``GrayscaleObservation``
  64 x 64 x 4 (the closest to gdrl's frames), one gymnasium env, stepped and reset as usual;
* gdrl's ``gdrl/GuideDog-v0`` gymnasium env, one world at a time, and in a
  ``gymnasium.vector.SyncVectorEnv`` of ``--sync-copies`` copies (what a gymnasium user gets);
* gdrl's batched ``GuideDogEnv`` through ``step_and_maybe_reset`` at ``--batch-vector`` and
  ``--batch-frames`` worlds (``benchmarks/env_throughput.py``'s measurement): as a user builds
  it (numba's kernels), on the tensor reference (``env.backend=torch``) eager and with its march
  compiled (``lidar.compile=true``), and for vectors also with 16 beams, as many as highway's
  ``LidarObservation`` has cells (gdrl's default is 64).

The ratios divide each gdrl row by highway-env's row of the same observation kind (vector rows by
the LiDAR row, frames rows by the grayscale row). A peer that is not installed is reported as
skipped.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from _records import write_records  # benchmarks/ is on sys.path when run as a script
from env_throughput import measure as measure_batched

HIGHWAY_OBSERVATIONS = {
    "vector": {"type": "LidarObservation"},
    "frames": {
        "type": "GrayscaleObservation",
        "observation_shape": (64, 64),
        "stack_size": 4,
        "weights": [0.2989, 0.5870, 0.1140],
        "scaling": 1.75,
    },
}


def _time_gym(env, *, steps: int, repeats: int, vector: bool = False) -> list[float]:
    """Rates of ``repeats`` blocks of ``steps`` random steps; a finished episode is reset (a
    ``SyncVectorEnv`` resets its copies itself)."""
    copies = env.num_envs if vector else 1
    env.reset(seed=0)
    env.action_space.seed(0)

    def block(n):
        for _ in range(n):
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            if not vector and (terminated or truncated):
                env.reset()

    block(max(2, steps // 5))  # warm-up
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        block(steps)
        rates.append(steps * copies / (time.perf_counter() - start))
    return rates


def _record(name: str, observation: str, worlds: int, rates: list[float], **extra) -> dict:
    return {
        "simulator": name,
        "observation": observation,
        "worlds": worlds,
        "world_steps_per_s": statistics.median(rates),
        "min": min(rates),
        "max": max(rates),
        **extra,
    }


def highway(observation: str, *, steps: int, repeats: int) -> dict:
    try:
        import highway_env  # noqa: F401  (registers highway-fast-v0)
    except ImportError:
        return {
            "simulator": "highway-fast-v0",
            "observation": observation,
            "skipped": "not installed",
        }
    env = gym.make("highway-fast-v0", config={"observation": HIGHWAY_OBSERVATIONS[observation]})
    rates = _time_gym(env, steps=steps, repeats=repeats)
    env.close()
    kind = HIGHWAY_OBSERVATIONS[observation]["type"]
    return _record(f"highway-fast-v0 ({kind})", observation, 1, rates)


def gdrl_gym(observation: str, copies: int, *, steps: int, repeats: int) -> dict:
    import gdrl  # noqa: F401  (registers gdrl/GuideDog-v0)

    kwargs = {"observation": observation, "pool_size": 16}
    if copies == 1:
        env = gym.make("gdrl/GuideDog-v0", **kwargs)
        rates = _time_gym(env, steps=steps, repeats=repeats)
        name = "gdrl/GuideDog-v0 (gymnasium, one world)"
    else:
        env = gym.vector.SyncVectorEnv(
            [lambda i=i: gym.make("gdrl/GuideDog-v0", seed=i, **kwargs) for i in range(copies)]
        )
        rates = _time_gym(env, steps=max(steps // copies, 5), repeats=repeats, vector=True)
        name = f"gdrl/GuideDog-v0 x{copies} (gymnasium SyncVectorEnv)"
    env.close()
    return _record(name, observation, copies, rates)


def gdrl_batched(
    observation: str,
    worlds: int,
    *,
    steps: int,
    repeats: int,
    backend: str = "auto",
    compile: bool = False,
    beams: int = 64,
) -> dict:
    rec = measure_batched(
        observation,
        worlds,
        steps=steps,
        repeats=repeats,
        device="cpu",
        compile=compile,
        beams=beams,
        backend=backend,
    )
    how = "" if backend == "auto" else f", env.backend={backend}"
    how += ", lidar.compile" if compile else ""
    return {
        "simulator": f"gdrl GuideDogEnv (batched, B={worlds}, {beams} beams{how})",
        "backend": backend,
        "compile": compile,
        "beams": beams,
        "observation": observation,
        "worlds": worlds,
        **{k: rec[k] for k in ("world_steps_per_s", "min", "max")},
    }


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--json", type=Path)
    parser.add_argument("--observation", choices=["vector", "frames", "both"], default="both")
    parser.add_argument("--steps", type=int, default=100, help="steps per timed block (gym envs)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--sync-copies", type=int, default=16, help="copies in the SyncVectorEnv")
    parser.add_argument("--batch-vector", type=int, default=1024, help="gdrl worlds, vector")
    parser.add_argument("--batch-frames", type=int, default=256, help="gdrl worlds, frames")
    parser.add_argument(
        "--no-compile", action="store_true", help="skip the compiled tensor-reference row"
    )
    args = parser.parse_args(argv)
    for name in ("steps", "repeats", "sync_copies", "batch_vector", "batch_frames"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    kinds = ["vector", "frames"] if args.observation == "both" else [args.observation]
    records = []
    print(f"{'simulator':<64} {'obs':>7} {'world-steps/s':>14} {'x highway':>10}")
    for kind in kinds:
        batch = args.batch_vector if kind == "vector" else args.batch_frames
        rows = [
            highway(kind, steps=args.steps, repeats=args.repeats),
            gdrl_gym(kind, 1, steps=args.steps, repeats=args.repeats),
            gdrl_gym(kind, args.sync_copies, steps=args.steps * 4, repeats=args.repeats),
            gdrl_batched(kind, batch, steps=30, repeats=args.repeats),
            gdrl_batched(kind, batch, steps=30, repeats=args.repeats, backend="torch"),
        ]
        if not args.no_compile:
            rows.append(
                gdrl_batched(
                    kind, batch, steps=30, repeats=args.repeats, backend="torch", compile=True
                )
            )
        if kind == "vector":  # as many beams as highway's LidarObservation has cells
            rows.append(gdrl_batched(kind, batch, steps=30, repeats=args.repeats, beams=16))
        base = rows[0].get("world_steps_per_s")
        for row in rows:
            if "skipped" in row:
                print(f"{row['simulator']:<64} {kind:>7} {'skipped: ' + row['skipped']:>25}")
                continue
            if base:
                row["ratio_to_highway"] = row["world_steps_per_s"] / base
            ratio = row.get("ratio_to_highway", np.nan)
            print(
                f"{row['simulator']:<64} {kind:>7} {row['world_steps_per_s']:>14,.0f} "
                f"{ratio:>10,.1f}",
                flush=True,
            )
        records += rows
    if args.json:
        write_records(args.json, records)
    return records


if __name__ == "__main__":
    main()
