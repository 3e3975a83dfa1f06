"""``python -m gdrl.bench.robustness (checkpoint=PATH | policy=NAME)``: a contender on frozen
suites under every follower model and perturbation level (``conf/robustness.yaml``).

Each cell runs the suite's episodes with the contender's env, the suite's world on top, and
``env.follower.model`` and ``env.perturbations`` set to the cell's; it reports safe success
(:mod:`gdrl.safety`) with its 95% bootstrap CI over episodes. The cell ``(rigid, none)`` is the
suite as :mod:`gdrl.bench` scores it. Writes ``robustness.json`` (every cell's summary),
``robustness.md`` (the table) and ``robustness.png`` (a heatmap of model x level).
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path
from typing import Any

import hydra
import numpy as np
from omegaconf import DictConfig, OmegaConf

from gdrl.bench.run import checkpoint_contender, policy_contender, resolve_suites, suite_env
from gdrl.cli import one_line_composition_errors, user_errors

log = logging.getLogger(__name__)

one_line_composition_errors()


def run_cell(contender, suite, follower: str, level: dict, device="cpu") -> dict[str, Any]:
    """Safe success and the summary of ``contender`` on ``suite`` with the person moving by
    ``follower`` and the faults ``level`` (``env.perturbations`` keys)."""
    from gdrl.evaluation.episodes import run_episodes
    from gdrl.evaluation.summary import summarize
    from gdrl.report import bootstrap_ci
    from gdrl.safety import is_safe_success

    began = time.perf_counter()
    level = dict(level or {})  # the level's faults replace the contender's own
    env = suite_env(contender.cfg, suite, device, follower={"model": follower}, perturbations=level)
    policy = contender.build(env, suite)
    results = run_episodes(env, policy, max_steps=int(suite.meta["world"]["max_steps"]))
    safe = np.array([float(is_safe_success(r)) for r in results])
    mean, low, high = bootstrap_ci(safe)
    summary = {k: v for k, v in summarize(results).items() if isinstance(v, (int, float))}
    return {"safe_success": [mean, low, high], "summary": summary,
            "wall_s": round(time.perf_counter() - began, 2)}  # fmt: skip


def check_grid(followers: list[str], levels: dict, suites=()) -> None:
    """ValueError naming the first follower model, level setting or suite that cannot run
    (a crowd suite: the crowd models read the rigid cane)."""
    from gdrl.envs.config import from_mapping
    from gdrl.sim.followers import FOLLOWER_MODELS
    from gdrl.sim.perturbations import PerturbationConfig

    unknown = [f for f in followers if f not in FOLLOWER_MODELS]
    if unknown or not followers:
        raise ValueError(f"robustness.followers: {unknown or 'none'}; known: {FOLLOWER_MODELS}")
    if not levels:
        raise ValueError("robustness.levels: none given")
    for name, level in levels.items():
        where = f"robustness.levels.{name}"
        from_mapping(PerturbationConfig, level or {}, where).validate(where)
    crowded = [s.name for s in suites if s.meta["world"].get("pedestrians", {}).get("count")]
    if crowded and set(followers) - {"rigid"}:
        raise ValueError(
            f"robustness.suites: {crowded} have people; the crowd reads the rigid cane"
        )


def run_grid(contender, suites, followers, levels: dict, device="cpu") -> dict[str, Any]:
    """Every ``(suite, follower, level)`` cell: ``{suite: {follower: {level: cell}}}``."""
    grid: dict[str, Any] = {}
    for suite in suites:
        for follower in followers:
            for name, level in levels.items():
                cell = run_cell(contender, suite, follower, level, device)
                grid.setdefault(suite.name, {}).setdefault(follower, {})[name] = cell
                log.info("%s %s %s: %.3f", suite.name, follower, name, cell["safe_success"][0])
    return grid


def grid_table(grid: dict[str, Any]) -> str:
    """Markdown: safe success [95% CI] per follower model (rows) and level (columns)."""
    lines = []
    for suite, rows in grid.items():
        levels = list(next(iter(rows.values())))
        lines += [f"**{suite}**", "", f"| follower | {' | '.join(levels)} |"]
        lines.append("|---|" + "---:|" * len(levels))
        for follower, cells in rows.items():
            text = [_ci(cells[level]["safe_success"]) for level in levels]
            lines.append(f"| {follower} | {' | '.join(text)} |")
        lines.append("")
    return "\n".join(lines)


def _ci(values) -> str:
    mean, low, high = values
    return f"{mean:.3f} [{low:.3f}, {high:.3f}]"


def plot_grid(grid: dict[str, Any], path: Path, title: str) -> None:
    """A heatmap of safe success, follower model x level, one panel per suite."""
    from gdrl.plotting import plt

    fig, axes = plt.subplots(1, len(grid), figsize=(4.2 * len(grid), 3.4), squeeze=False)
    for ax, (suite, rows) in zip(axes[0], grid.items(), strict=True):
        followers, levels = list(rows), list(next(iter(rows.values())))
        values = np.array([[rows[f][lv]["safe_success"][0] for lv in levels] for f in followers])
        image = ax.imshow(values, vmin=0, vmax=1, cmap="RdYlGn")
        for (i, j), value in np.ndenumerate(values):
            ax.text(j, i, f"{value:.2f}", ha="center", va="center")
        ax.set_xticks(range(len(levels)), levels)
        ax.set_yticks(range(len(followers)), followers)
        ax.set_xlabel("perturbation level")
        ax.set_title(suite)
    fig.colorbar(image, ax=axes[0].tolist(), label="safe success")
    fig.suptitle(title, y=1.04)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


@hydra.main(version_base="1.3", config_path="../../conf", config_name="robustness")
def main(cfg: DictConfig) -> None:
    with user_errors():
        _main(cfg)


def _main(cfg: DictConfig) -> None:
    from gdrl.train import resolve_device

    out_dir = Path(hydra.core.hydra_config.HydraConfig.get().runtime.output_dir)
    if (cfg.checkpoint is None) == (cfg.get("policy") is None):
        raise ValueError("robustness: give checkpoint=PATH (an agent) or policy=NAME (a baseline)")
    if cfg.checkpoint is None:
        contender = policy_contender(cfg)
    else:
        trust = bool(cfg.trust_checkpoint)
        contender = checkpoint_contender(cfg.checkpoint, trust=trust, variant=cfg.get("variant"))
    levels = OmegaConf.to_container(cfg.levels, resolve=True)
    suites = resolve_suites([str(s) for s in cfg.suites])
    check_grid(list(cfg.followers), levels, suites)
    grid = run_grid(contender, suites, list(cfg.followers), levels, resolve_device(str(cfg.device)))
    task = hydra.core.hydra_config.HydraConfig.get().overrides.task
    command = " ".join(["python -m gdrl.bench.robustness", *(o for o in task if "hydra." not in o)])
    record = {"agent": {"name": contender.name, **contender.facts}, "command": command,
              "levels": levels, "grid": grid}  # fmt: skip
    (out_dir / "robustness.json").write_text(json.dumps(record, indent=1))
    table = grid_table(grid)
    (out_dir / "robustness.md").write_text(f"{contender.name}: `{command}`\n\n{table}")
    plot_grid(grid, out_dir / "robustness.png", f"{contender.name}: safe success")
    print(table)


if __name__ == "__main__":
    main()
