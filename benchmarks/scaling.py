"""How gdrl's simulator scales: world-steps/s as the batch, the LiDAR beams and the map grow.

    python benchmarks/scaling.py --json outputs/bench/scaling.json --plot outputs/bench/scaling.png

Three sweeps, vector observations, random actions (``env_throughput.measure``):

* ``batch``: B = 1 ... 4096 worlds, 64 beams, 100 x 100 map;
* ``beams``: 8 ... 512 beams at ``--batch`` worlds;
* ``map``: an n x n map of 0.2 m cells (n = 50 ... 800: 10 m to 160 m) at ``--batch`` worlds;
* ``resolution``: a 20 m map of n x n cells (0.4 m ... 0.05 m cells) at ``--batch`` worlds. Rays
  cross n/100 times as many cells, and the bodies' collision lattices (half a cell apart over the
  robot's footprint and the follower's disc) grow as n squared.

For each point it reports the cost of a world-step (seconds per world per step) relative to the
sweep's first point, divided by the growth of the swept size: ``growth_vs_linear`` <= 1 means the
cost grows no worse than linearly. The plot has one panel per sweep.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch
from _records import write_records  # benchmarks/ is on sys.path when run as a script
from env_throughput import measure

SWEEPS = {
    "batch": [1, 4, 16, 64, 256, 1024, 4096],
    "beams": [8, 16, 32, 64, 128, 256, 512],
    "map": [50, 100, 200, 400, 800],
    "resolution": [50, 100, 200, 400],
}


def point(sweep: str, value: int, *, batch: int, steps: int, repeats: int, device: str) -> dict:
    kwargs = {"steps": steps, "repeats": repeats, "device": device, "compile": False}
    if sweep == "batch":
        rec = measure("vector", value, beams=64, **kwargs)
    elif sweep == "beams":
        rec = measure("vector", batch, beams=value, **kwargs)
    elif sweep == "map":  # value x value cells of 0.2 m
        rec = measure("vector", batch, beams=64, map_size=[value, value], pool_size=16, **kwargs)
    else:  # a 20 m map of value x value cells
        rec = measure(
            "vector",
            batch,
            beams=64,
            map_size=[value, value],
            resolution=20.0 / value,
            pool_size=16,
            **kwargs,
        )
    return {"sweep": sweep, "value": value, **rec}


def add_growth(records: list[dict]) -> None:
    """Cost of a world-step relative to the sweep's first point, per unit of size growth."""
    first = records[0]
    for rec in records:
        size_growth = rec["value"] / first["value"]
        # the batch sweep's cost is per world-step; beams and map cost per step of the batch
        cost_growth = first["world_steps_per_s"] / rec["world_steps_per_s"]
        rec["step_cost_growth"] = cost_growth * (size_growth if rec["sweep"] == "batch" else 1)
        rec["growth_vs_linear"] = rec["step_cost_growth"] / size_growth


def plot(records: list[dict], path: Path) -> None:
    from gdrl.plotting import plt

    fig, axes = plt.subplots(1, 4, figsize=(17, 3.8))
    labels = {
        "batch": ("worlds B", "world-steps/s"),
        "beams": ("LiDAR beams", "world-steps/s"),
        "map": ("map side [cells of 0.2 m]", "world-steps/s"),
        "resolution": ("cells across a 20 m map", "world-steps/s"),
    }
    for ax, (sweep, (xlabel, ylabel)) in zip(axes, labels.items(), strict=True):
        rows = [r for r in records if r["sweep"] == sweep]
        if not rows:
            ax.axis("off")
            continue
        x = [r["value"] for r in rows]
        y = [r["world_steps_per_s"] for r in rows]
        ax.loglog(x, y, "o-", label="measured")
        if sweep == "batch":  # linear cost = constant rate per world
            ax.loglog(x, [y[0] * v / x[0] for v in x], "k:", label="perfect batching")
        else:  # linear cost growth = rate falling as 1/size
            ax.loglog(x, [y[0] * x[0] / v for v in x], "k:", label="linear cost")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
        ax.set_title(
            f"{sweep} sweep" + ("" if sweep == "batch" else f", B={rows[0]['batch_size']}")
        )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--json", type=Path)
    parser.add_argument("--plot", type=Path)
    parser.add_argument("--sweeps", nargs="+", choices=list(SWEEPS), default=list(SWEEPS))
    parser.add_argument(
        "--batch", type=int, default=256, help="worlds for the beams and map sweeps"
    )
    parser.add_argument("--max-batch", type=int, default=4096)
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args(argv)
    for name in ("batch", "max_batch", "steps", "repeats"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    if args.device.startswith("cuda") and not torch.cuda.is_available():
        parser.error("--device cuda, but CUDA is not available here")
    torch.set_grad_enabled(False)
    records = []
    print(f"{'sweep':>6} {'value':>6} {'world-steps/s':>14} {'growth vs linear':>17}")
    for sweep in args.sweeps:
        values = [v for v in SWEEPS[sweep] if sweep != "batch" or v <= args.max_batch]
        rows = []
        for value in values:
            steps = args.steps if sweep != "batch" or value >= 16 else args.steps * 4
            rows.append(
                point(
                    sweep,
                    value,
                    batch=args.batch,
                    steps=steps,
                    repeats=args.repeats,
                    device=args.device,
                )
            )
        add_growth(rows)
        for r in rows:
            print(
                f"{sweep:>6} {r['value']:>6} {r['world_steps_per_s']:>14,.0f} "
                f"{r['growth_vs_linear']:>17.2f}",
                flush=True,
            )
        records += rows
    if args.json:
        write_records(args.json, records)
    if args.plot:
        plot(records, args.plot)
    return records


if __name__ == "__main__":
    main()
