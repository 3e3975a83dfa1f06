"""Agents against baselines, per scenario: the table :mod:`gdrl.report` writes for a directory of
evaluation runs (``python -m gdrl.evaluate -m policy=...`` and ``checkpoint=...``).

Each row is a variant on one scenario, each cell a mean with its 95% bootstrap CI:

* over seeds for agents (one run per trained seed, :func:`gdrl.report.bootstrap_ci` of the runs'
  summaries);
* over episodes for a baseline evaluated once: it is deterministic, so its only spread is the
  episodes' (the bootstrap of the per-episode values of its ``eval.json``).
"""

from __future__ import annotations

import math
from collections import defaultdict

from gdrl.safety import is_safe_success

__all__ = ["COMPARED", "comparison_table", "is_comparison"]

# (summary key, per-episode value, header)
COMPARED = (
    ("safe_success_rate", is_safe_success, "safe success"),
    ("spl", lambda e: e.get("spl"), "SPL"),
    ("robot_collision_rate", lambda e: e["robot_collision"], "robot coll."),
    ("follower_collision_rate", lambda e: e["follower_collision"], "follower coll."),
    ("cane_collision_rate", lambda e: e.get("cane_collision", False), "cane coll."),
    ("jackknife_rate", lambda e: e.get("jackknife", False), "jackknife"),
)
# with pedestrians in the worlds, the column that says how often one was hit
PEDESTRIAN_COLUMN = (
    "pedestrian_collision_rate",
    lambda e: e.get("pedestrian_collision"),
    "pedestrian coll.",
)


def is_comparison(runs) -> bool:
    """Whether ``runs`` call for the comparison table: a baseline among them, or several
    scenarios."""
    return any(r.kind == "baseline" for r in runs) or len({r.scenario for r in runs}) > 1


def comparison_table(runs, bootstrap_ci, fmt) -> list[str]:
    """Markdown lines: one table per scenario, a row per variant (agents first)."""
    groups = defaultdict(lambda: defaultdict(list))
    for run in runs:
        groups[run.scenario][(run.kind != "agent", run.variant)].append(run)
    lines = [
        "## Agents against baselines, mean [95% bootstrap CI]",
        "",
        "Over seeds for agents, over episodes for a baseline run once (deterministic). "
        "Decision time: wall time of one batched decision for all worlds, on this machine.",
        "",
    ]
    for scenario in sorted(groups):
        members_of = groups[scenario]
        columns = COMPARED
        if any(
            r.summary.get(PEDESTRIAN_COLUMN[0]) is not None for m in members_of.values() for r in m
        ):
            columns = (*COMPARED, PEDESTRIAN_COLUMN)
        header = " | ".join(h for _, _, h in columns)
        lines += [
            f"### {scenario}",
            "",
            f"| variant | n | {header} | decision [ms] |",
            "|---|---:|" + "---|" * len(columns) + "---:|",
        ]
        for (_, variant), members in sorted(members_of.items()):
            cells, n = _cells(members, bootstrap_ci, fmt, columns)
            ms = [r.summary.get("decision_ms_per_step") for r in members]
            ms = [m for m in ms if m is not None]
            timing = f"{sum(ms) / len(ms):.1f}" if ms else "–"
            lines.append(f"| {variant} | {n} | " + " | ".join(cells) + f" | {timing} |")
        lines.append("")
    return lines


def _cells(members, bootstrap_ci, fmt, columns=COMPARED) -> tuple[list[str], str]:
    """The row's cells and its ``n`` (``3 seeds``, ``64 episodes``)."""
    if len(members) == 1 and members[0].kind == "baseline" and members[0].episodes:
        episodes = members[0].episodes
        cells = [
            fmt(*bootstrap_ci([_number(value(e)) for e in episodes])) for _, value, _ in columns
        ]
        return cells, f"{len(episodes)} episodes"
    cells = [fmt(*bootstrap_ci([r.summary.get(key) for r in members])) for key, _, _ in columns]
    return cells, f"{len(members)} seeds" if members[0].kind == "agent" else f"{len(members)} runs"


def _number(value) -> float:
    if value is None:
        return math.nan
    return float(value)
