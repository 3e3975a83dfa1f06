"""``python -m gdrl.bench.robustness_board DIR... --out FILE``: robustness grids of several runs
(``robustness.json`` under each ``DIR``) as one table per contender, each cell the mean safe
success over that contender's runs (its seeds) with the 95% bootstrap CI over them (a single
run keeps its CI over episodes), and a heatmap of the means beside ``FILE``."""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

from gdrl.bench.robustness import grid_table, plot_grid
from gdrl.cli import user_errors

__all__ = ["merged_grids"]


def merged_grids(records: list[dict]) -> dict[str, dict]:
    """``{contender: grid}``: per cell, the mean [95% CI] of the runs' safe success (of a single
    run, its own CI over episodes)."""
    from gdrl.report import bootstrap_ci

    runs = defaultdict(list)
    for record in records:
        runs[record["agent"]["name"]].append(record["grid"])
    merged = {}
    for name, grids in runs.items():
        shape = [
            (s, f, lv) for s, rows in grids[0].items() for f, cells in rows.items() for lv in cells
        ]
        grid: dict = {}
        for suite, follower, level in shape:
            try:
                values = [g[suite][follower][level]["safe_success"][0] for g in grids]
            except KeyError as err:
                raise ValueError(f"{name}: its runs have different grids (no {err})") from None
            own = grids[0][suite][follower][level]["safe_success"]  # one run: its episodes' CI
            ci = list(bootstrap_ci(values)) if len(values) > 1 else list(own)
            cell = {"safe_success": ci, "runs": len(values)}
            grid.setdefault(suite, {}).setdefault(follower, {})[level] = cell
        merged[name] = grid
    return merged


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dirs", nargs="+", help="folders holding robustness.json files")
    parser.add_argument("--out", required=True, help="the markdown file to write")
    parser.add_argument("--title", default="Robustness board", help="the page's heading")
    args = parser.parse_args(argv)
    with user_errors():
        paths = sorted({p for d in args.dirs for p in Path(d).rglob("robustness.json")})
        if not paths:
            raise ValueError(f"no robustness.json under {args.dirs}")
        records = [json.loads(p.read_text()) for p in paths]
        out = Path(args.out)
        lines = [f"# {args.title}", ""]
        for name, grid in merged_grids(records).items():
            runs = [r for r in records if r["agent"]["name"] == name]
            lines += [f"## {name} ({len(runs)} run{'s' * (len(runs) > 1)})", ""]
            lines += [f"`{r['command']}`  " for r in runs] + ["", grid_table(grid)]
            picture = out.with_name(f"{out.stem}_{_slug(name)}.png")
            plot_grid(grid, picture, f"{name}: safe success, mean of {len(runs)}")
            lines += [f"![{name}]({picture.name})", ""]
        out.write_text("\n".join(lines))
        print(f"wrote {out}")


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in name).strip("_").lower()


if __name__ == "__main__":
    main()
