"""Microseconds per call of the pair's step: the tensor code (:func:`gdrl.sim.kinematics.step`)
against its numba twin (:func:`gdrl.sim.kernels.pair_step`), for several batch sizes.

    python benchmarks/kinematics.py --json outputs/bench/kinematics.json
    python benchmarks/kinematics.py --env --batch-sizes 1 64   # the env's whole step as well

Random states, speeds and turn rates, 4 RK4 substeps of 0.5 s steps. The two take their timed
blocks in turn, ``--repeats`` blocks of ``--calls`` calls each, and the table gives each one's
median block and the median of the blocks' ratios. With ``--env`` the default env's whole
``step_and_maybe_reset`` is timed the same way, with the kernel and with the tensor kinematics
(the kernel switched off for its blocks).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import torch
from _records import write_records  # benchmarks/ is on sys.path when run as a script

from gdrl.sim import kernels, kinematics


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--json", type=Path)
    parser.add_argument("--batch-sizes", type=int, nargs="+", default=[1, 64, 1024, 2048, 4096])
    parser.add_argument("--calls", type=int, default=50, help="calls per timed block")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--env", action="store_true", help="time the env's whole step too")
    args = parser.parse_args(argv)
    if min(args.batch_sizes) < 1:
        parser.error("--batch-sizes must all be >= 1")
    if args.calls < 1 or args.repeats < 1:
        parser.error("--calls and --repeats must be >= 1")
    if not kernels.available("cpu"):
        print("numba's kernels are not available here: nothing to compare")
        return []
    records = []
    print(f"{'B':>6} {'tensor [us]':>12} {'kernel [us]':>12} {'speed-up':>9}  timed")
    measures = [("pair step", _measure)] + ([("env step", _measure_env)] if args.env else [])
    for batch in args.batch_sizes:
        for what, measure in measures:
            r = {"what": what, **measure(batch, args.calls, args.repeats)}
            records.append(r)
            print(
                f"{batch:>6} {r['tensor_us']:>12,.1f} {r['kernel_us']:>12,.1f} "
                f"{r['speed_up']:>8.2f}x  {what}"
            )
    if args.json:
        write_records(args.json, records)
    return records


def _measure(batch: int, calls: int, repeats: int) -> dict:
    g = torch.Generator().manual_seed(0)
    state = torch.randn(batch, 4, generator=g)
    v, omega = torch.rand(batch, generator=g) * 0.4, torch.randn(batch, generator=g) * 0.5
    kw = dict(cane_length=1.5, hitch_offset=0.25, substeps=4)
    steps = {
        "tensor": lambda: kinematics.step(state, v, omega, 0.5, **kw),
        "kernel": lambda: kernels.pair_step(state, v, omega, 0.5, **kw),
    }
    return _interleaved(steps, batch, calls, repeats)


def _measure_env(batch: int, calls: int, repeats: int) -> dict:
    import gdrl

    dispatch = kinematics._in_kernel
    envs = {name: gdrl.make_env(batch_size=[batch], pool_size=64) for name in ("tensor", "kernel")}
    tds = {name: env.reset() for name, env in envs.items()}
    g = torch.Generator().manual_seed(0)

    def stepper(name):
        def step():
            kinematics._in_kernel = dispatch if name == "kernel" else (lambda *_: False)
            td = tds[name]
            td["action"] = torch.randint(envs[name].n_actions, (batch,), generator=g)
            _, tds[name] = envs[name].step_and_maybe_reset(td)

        return step

    try:
        return _interleaved({name: stepper(name) for name in envs}, batch, calls, repeats)
    finally:
        kinematics._in_kernel = dispatch


def _interleaved(steps: dict, batch: int, calls: int, repeats: int) -> dict:
    """``steps`` (``tensor`` and ``kernel``) timed in turns of ``calls`` calls, the order
    reversed every other repeat."""
    blocks = {name: [] for name in steps}
    for step in steps.values():
        step()  # warm-up (and the kernel's compilation)
    for repeat in range(repeats):
        order = list(steps) if repeat % 2 == 0 else list(steps)[::-1]
        for name in order:
            start = time.perf_counter()
            for _ in range(calls):
                steps[name]()
            blocks[name].append((time.perf_counter() - start) / calls * 1e6)
    ratios = [t / k for t, k in zip(blocks["tensor"], blocks["kernel"], strict=True)]
    return {
        "batch_size": batch,
        "tensor_us": statistics.median(blocks["tensor"]),
        "kernel_us": statistics.median(blocks["kernel"]),
        "speed_up": statistics.median(ratios),
    }


if __name__ == "__main__":
    main()
