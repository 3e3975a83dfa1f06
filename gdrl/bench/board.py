"""The leaderboard: ``python -m gdrl.bench.board DIR... [--out FILE]``.

Reads every ``bench.json`` under the directories, groups the runs by contender (an agent's
seeds are one row), and writes markdown: safe success per suite, then a table per suite with
safe success, SPL, collisions by body, jackknifes, pedestrian contacts and the time to goal.
Each cell is a mean with its 95% bootstrap CI (:func:`gdrl.report.bootstrap_ci`): over seeds
for an agent trained several times, over episodes for one run (a baseline is deterministic).
Runs scored on different versions of a suite (another hash) are not compared: that is an error.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

from gdrl.bench.run import BENCH_FORMAT
from gdrl.comparison import COMPARED, PEDESTRIAN_COLUMN

__all__ = ["BoardError", "board", "find_benches", "main"]

TIME = ("mean_time_to_goal_s", lambda e: e.get("time_to_goal_s") if e["success"] else None)
COLUMNS = (*COMPARED, PEDESTRIAN_COLUMN, (*TIME, "time to goal [s]"))


class BoardError(ValueError):
    """Bench runs that cannot be put on one board."""


def find_benches(roots: list[str | Path]) -> list[tuple[Path, dict[str, Any]]]:
    """Every ``bench.json`` under ``roots``, read; a file that is not one is an error."""
    found = []
    for root in map(Path, roots):
        paths = [root] if root.is_file() else sorted(root.rglob("bench.json"))
        for path in paths:
            try:
                record = json.loads(path.read_text())
            except (OSError, json.JSONDecodeError) as err:
                raise BoardError(f"{path}: not a bench.json ({err})") from err
            if not isinstance(record, dict) or record.get("format") != BENCH_FORMAT:
                raise BoardError(f"{path}: not a {BENCH_FORMAT} record")
            _check_record(record, path)
            found.append((path, record))
    if not found:
        raise BoardError(f"no bench.json under {[str(r) for r in roots]}")
    return found


def _check_record(record: dict[str, Any], path: Path) -> None:
    """The parts of a bench.json the board reads, typed; a BoardError naming the file if not."""
    agent, suites = record.get("agent"), record.get("suites")
    if not isinstance(agent, dict) or not all(
        isinstance(agent.get(k), str) for k in ("name", "kind")
    ):
        raise BoardError(f"{path}: 'agent' lacks its 'name' and 'kind'")
    if not isinstance(suites, dict) or not isinstance(record.get("gdrl_version"), str):
        raise BoardError(f"{path}: lacks 'suites' or 'gdrl_version'")
    for name, result in suites.items():
        parts = (result.get(k) if isinstance(result, dict) else None for k in PARTS)
        if not all(isinstance(p, t) for p, t in zip(parts, PARTS.values(), strict=True)):
            raise BoardError(f"{path}: suite {name} lacks {list(PARTS)}")
        if not all(isinstance(row, dict) for row in result["rows"]):
            raise BoardError(f"{path}: suite {name}'s rows are not episodes")


PARTS = {"hash": str, "episodes": int, "summary": dict, "rows": list}  # of a suite's result


def board(benches: list[tuple[Path, dict[str, Any]]], title: str = "gdrl-bench") -> str:
    """The board's markdown for ``benches`` (:func:`find_benches`)."""
    from gdrl.report import bootstrap_ci

    suites = _suites(benches)
    rows = defaultdict(list)  # (kind, name) -> records
    for _, record in benches:
        rows[(record["agent"]["kind"], record["agent"]["name"])].append(record)
    order = sorted(rows, key=lambda key: (key[0] != "agent", key[1]))
    lines = [f"# {title}", "", _preamble(benches, suites), ""]
    lines += ["## Safe success", "", "| contender | n | " + " | ".join(suites) + " |"]
    lines.append("|---|---:|" + "---|" * len(suites))
    for key in order:
        cells = [_cell(rows[key], s, COLUMNS[0], bootstrap_ci) for s in suites]
        lines.append(f"| {key[1]} | {_n(rows[key])} | " + " | ".join(cells) + " |")
    for suite in suites:
        header = " | ".join(h for *_, h in COLUMNS)
        lines += ["", f"## {suite}", "", f"| contender | n | {header} |"]
        lines.append("|---|---:|" + "---|" * len(COLUMNS))
        for key in order:
            if not any(suite in r["suites"] for r in rows[key]):
                continue
            cells = [_cell(rows[key], suite, column, bootstrap_ci) for column in COLUMNS]
            scored = [r for r in rows[key] if suite in r["suites"]]
            lines.append(f"| {key[1]} | {_n(scored, [suite])} | " + " | ".join(cells) + " |")
    return "\n".join(lines + _commands(rows, order)) + "\n"


def _commands(rows, order) -> list[str]:
    """How each row was made: its training and bench command lines, as the runs recorded them."""
    lines = ["", "## The commands", ""]
    for key in order:
        made = []
        for record in rows[key]:
            made += [record["agent"].get("trained_by"), record.get("command")]
        made = [c for c in dict.fromkeys(made) if c]
        if made:
            lines += [f"{key[1]}:", "", "```bash", *made, "```", ""]
    return lines if len(lines) > 3 else []


def _suites(benches) -> list[str]:
    """The suites in the order of the run that scored the most (its set's order), then any
    others as first seen; an error if one was scored on two versions."""
    hashes: dict[str, dict[str, list[str]]] = defaultdict(lambda: defaultdict(list))
    for path, record in sorted(benches, key=lambda b: -len(b[1]["suites"])):
        for name, result in record["suites"].items():
            hashes[name][result["hash"]].append(str(path))
    for name, versions in hashes.items():
        if len(versions) > 1:
            where = "; ".join(f"{h[:19]}...: {', '.join(p)}" for h, p in versions.items())
            raise BoardError(f"suite {name} was scored on different contents ({where})")
    return list(hashes)


def _preamble(benches, suites) -> str:
    versions = sorted({r["gdrl_version"] for _, r in benches})
    hashes = {n: r["suites"][n]["hash"] for _, r in benches for n in r["suites"]}
    frozen = ", ".join(f"`{n}` ({hashes[n][7:19]})" for n in suites)
    return (
        f"{len(benches)} runs, gdrl {', '.join(versions)}; suites (content hash): {frozen}. "
        "Mean [95% bootstrap CI]: over seeds for an agent trained several times, over episodes "
        "for a single run. Time to goal: over the episodes that reached it."
    )


def _cell(records, suite: str, column, bootstrap_ci) -> str:
    key, value, _ = column
    scored = [r["suites"][suite] for r in records if suite in r["suites"]]
    if not scored:
        return "–"
    if len(scored) == 1:
        values = [_number(value(e)) for e in scored[0]["rows"]]
    else:
        values = [_number(s["summary"].get(key)) for s in scored]
    if all(math.isnan(v) for v in values):
        return "–"
    mean, low, high = bootstrap_ci(values)
    digits = 1 if key == TIME[0] else 3
    if math.isnan(low):
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def _n(records, suites=None) -> str:
    """``3 seeds`` (or ``2 runs`` of a baseline); one run: ``1 run``, or on one suite its
    ``64 episodes``."""
    if len(records) > 1:
        kind = "seeds" if records[0]["agent"]["kind"] == "agent" else "runs"
        return f"{len(records)} {kind}"
    if suites is None:
        return "1 run"
    return f"{records[0]['suites'][suites[0]]['episodes']} episodes"


def _number(value) -> float:
    return math.nan if value is None else float(value)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m gdrl.bench.board", description=__doc__)
    parser.add_argument("dirs", nargs="+", help="directories (or bench.json files) to read")
    parser.add_argument("--out", type=Path, help="write the board here (default: print it)")
    parser.add_argument("--title", default="gdrl-bench", help="the board's heading")
    args = parser.parse_args(argv)
    try:
        text = board(find_benches(args.dirs), title=args.title)
    except BoardError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)
    else:
        print(text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
