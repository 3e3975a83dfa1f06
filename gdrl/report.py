"""The report of a multirun: ``python -m gdrl.report DIR`` (DIR: a multirun directory).

It finds every run under DIR (a directory with ``.hydra/config.yaml``) and groups the runs by
variant (the summary's ``variant``: a training run's ``variant=NAME`` or its reward and the
shield it trained under; else the reward config's ``name``). For each variant it writes into ``DIR/report.md``:

* the final evaluation metrics (``eval.json``) as mean and 95% bootstrap CI over seeds
  (``scipy.stats.bootstrap``), with the number of seeds;
* ``report_reward.png``: episode reward against frames, mean over seeds with a 95% bootstrap
  band (Fig. 7 style);
* ``report_loss.png``: loss against updates (Fig. 8 style);
* ``report_trajectories.png``: robot and follower paths of each variant (its lowest seed) on the
  same held-out episodes, side by side (Fig. 6 style). The maps are rebuilt from the run's config
  (the held-out pool is a pure function of it), so the runs need only keep the paths.

A directory of evaluation runs that includes a baseline (``python -m gdrl.evaluate -m
policy=...``) or spans several scenarios gets instead the table of agents against baselines, one
per scenario (:mod:`gdrl.comparison`): an evaluated checkpoint is named by the agent it trained
(``D3QN paper (random-trained)``), a baseline by its policy.

A run whose files are missing or unreadable is named in the report and left out; the others are
still reported.
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
import math
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from scipy import stats

from gdrl.cli import user_errors
from gdrl.comparison import comparison_table, is_comparison
from gdrl.envs.factory import scenario_label
from gdrl.evaluation import PEDESTRIAN_METRICS, SUMMARY_METRICS
from gdrl.plotting import plt
from gdrl.safety import safe_success_rate

__all__ = ["Run", "bootstrap_ci", "find_runs", "write_report"]

log = logging.getLogger(__name__)

METRICS = SUMMARY_METRICS  # the rows of the table: every rate and mean of an evaluation


@dataclass
class Run:
    path: Path
    variant: str = ""
    seed: int | None = None
    summary: dict = field(default_factory=dict)
    reward_curve: tuple[np.ndarray, np.ndarray] | None = None
    loss_curve: tuple[np.ndarray, np.ndarray] | None = None
    trajectories: list = field(default_factory=list)
    problem: str | None = None
    kind: str = "agent"  # agent | baseline (an evaluation of policy=NAME)
    scenario: str = ""  # random | corridor | map:<stem>
    episodes: list = field(default_factory=list)  # eval.json's per-episode rows

    @property
    def config(self):
        from omegaconf import OmegaConf

        return OmegaConf.load(self.path / ".hydra" / "config.yaml")


def _read_curve(path: Path):
    if not path.is_file():
        return None
    with path.open() as f:
        rows = [(float(r[0]), float(r[1])) for r in csv.reader(f) if len(r) >= 2]
    if not rows:
        return None
    x, y = np.array(rows).T
    return x, y


def find_runs(root: str | Path) -> list[Run]:
    """Every run under ``root``; a run that cannot be read carries its ``problem``."""
    root = Path(root)
    runs = []
    for config_path in sorted(root.rglob(".hydra/config.yaml")):
        run = Run(config_path.parent.parent)
        try:
            config = yaml.safe_load(config_path.read_text())
            run.variant = str(config["reward"]["name"])
            run.seed = int(config["seed"])
        except (yaml.YAMLError, KeyError, TypeError, ValueError) as err:
            run.problem = f"unreadable .hydra/config.yaml ({err})"
            runs.append(run)
            continue
        eval_path = run.path / "eval.json"
        try:
            payload = json.loads(eval_path.read_text())
            run.summary = payload["summary"]
            episodes = run.episodes = payload.get("episodes") or []
            _identify(run, config)
            if episodes:  # scored by today's rule, whatever rule wrote the summary
                run.summary["safe_success_rate"] = safe_success_rate(episodes)
            run.trajectories = payload.get("trajectories", [])
            run.reward_curve, run.loss_curve = _curves(payload.get("curves"), run.path)
        except FileNotFoundError:
            run.problem = "no eval.json (the run failed or has not finished)"
        except (json.JSONDecodeError, KeyError, TypeError) as err:
            run.problem = f"corrupt eval.json ({err})"
        runs.append(run)
    return runs


def _identify(run: Run, config: dict) -> None:
    """A run's kind, variant and scenario: a baseline by its policy's name, an evaluated
    checkpoint by its agent (``variant``), a training run by its ``variant`` or its reward."""
    summary = run.summary
    run.kind = "baseline" if summary.get("policy") else "agent"
    run.variant = str(summary.get("policy") or summary.get("variant") or run.variant)
    run.scenario = str(summary.get("scenario") or scenario_label(config.get("env") or {}))


def _curves(curves: dict | None, run_dir: Path):
    """``(reward_curve, loss_curve)`` from eval.json's ``curves``; for an eval.json without them,
    from the CSV logger's files of the run."""
    if curves is None:
        scalars = run_dir / "train" / "scalars" / "train"
        return _read_curve(scalars / "episode_reward.csv"), _read_curve(scalars / "loss.csv")

    def curve(x, y):
        return (np.asarray(curves[x], float), np.asarray(curves[y], float)) if curves[x] else None

    return curve("frames", "episode_reward"), curve("updates", "loss")


def bootstrap_ci(values, confidence: float = 0.95, seed: int = 0) -> tuple[float, float, float]:
    """Mean and the ``confidence`` bootstrap interval of the mean; NaN bounds for < 2 values."""
    data = np.asarray([v for v in values if v is not None and not math.isnan(v)], dtype=float)
    if data.size == 0:
        return math.nan, math.nan, math.nan
    mean = float(data.mean())
    if data.size < 2 or np.all(data == data[0]):
        return mean, (mean if data.size > 1 else math.nan), (mean if data.size > 1 else math.nan)
    res = stats.bootstrap(
        (data,),
        np.mean,
        confidence_level=confidence,
        n_resamples=2000,
        random_state=np.random.default_rng(seed),
    )
    return mean, float(res.confidence_interval.low), float(res.confidence_interval.high)


def _band(curves, points: int = 100):
    """Mean and 95% bootstrap band of curves ``[(x, y)]`` on a common grid of x."""
    end = min(x[-1] for x, _ in curves)
    start = max(x[0] for x, _ in curves)
    grid = np.linspace(start, end, points)
    values = np.stack([np.interp(grid, x, y) for x, y in curves])
    mean = values.mean(axis=0)
    if len(curves) < 2:
        return grid, mean, mean, mean
    res = stats.bootstrap(
        (values,),
        np.mean,
        axis=0,
        confidence_level=0.95,
        n_resamples=1000,
        random_state=np.random.default_rng(0),
    )
    return grid, mean, res.confidence_interval.low, res.confidence_interval.high


def _plot_bands(groups: dict[str, list], path: Path, *, xlabel: str, ylabel: str, title: str):
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    for (variant, curves), color in zip(
        sorted(groups.items()), ("tab:blue", "tab:orange", "tab:green", "tab:red"), strict=False
    ):
        if not curves:
            continue
        grid, mean, low, high = _band(curves)
        ax.plot(grid, mean, color=color, lw=2, label=f"{variant} (n={len(curves)})")
        ax.fill_between(grid, low, high, color=color, alpha=0.25)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _held_out_setup(run: Run) -> dict:
    """What decides a run's held-out episodes: its env (reward aside) and the held-out set's
    size, seed and episode length (not how the run chose its snapshot)."""
    from omegaconf import OmegaConf

    cfg = OmegaConf.to_container(run.config, resolve=True)
    held_out = {
        k: (cfg.get("eval") or {}).get(k) for k in ("episodes", "scenario_seed", "max_steps")
    }
    return {"env": cfg.get("env"), "eval": held_out}


def _plot_side_by_side(variants: dict[str, list[Run]], path: Path, episodes: int = 3) -> str | None:
    """Fig. 6 style: each variant's lowest seed on the same held-out episodes. Returns why it was
    not drawn, or ``None`` once drawn."""
    from gdrl.envs.factory import env_kind, guide_dog_env, make_env
    from gdrl.evaluation import trajectory_records
    from gdrl.plotting import plot_trajectories

    shown = {}
    for variant, runs in sorted(variants.items()):
        with_paths = [r for r in runs if r.trajectories]
        if with_paths:
            shown[variant] = min(with_paths, key=lambda r: r.seed)
    if len(shown) < 2:
        return "fewer than two variants kept trajectories in eval.json"
    try:
        setups = {v: _held_out_setup(r) for v, r in shown.items()}
    except Exception as err:  # a config that no longer builds: say so, report the rest
        return f"a run's config could not be read ({err})"
    first = next(iter(setups.values()))
    if first["env"] is None or env_kind(first) != "guide_dog":
        return "the runs are not guide-dog runs (no maps to draw)"
    if any(s != first for s in setups.values()):
        return "the variants were evaluated on different held-out settings (env or eval differ)"
    by_variant = {
        v: {rec.episode: rec for rec in trajectory_records({"trajectories": r.trajectories}, v)}
        for v, r in shown.items()
    }
    common = sorted(set.intersection(*(set(recs) for recs in by_variant.values())))[:episodes]
    if not common:
        return "the variants kept paths of different episodes"
    cfg = next(iter(shown.values())).config
    env = make_env(
        cfg,
        batch_size=[1],
        pool_size=int(cfg.eval.episodes),
        scenario_seed=int(cfg.eval.scenario_seed),
    )
    base = guide_dog_env(env)
    for variant, run in shown.items():
        for rec in by_variant[variant].values():
            rec.label = f"{variant} (seed {run.seed})"
    records = [by_variant[v][e] for e in common for v in sorted(by_variant)]
    plot_trajectories(
        base.pool,
        records,
        path,
        columns=len(by_variant),
        title="Greedy agents on the same held-out episodes (cf. Fig. 6): robot yellow, follower red",
    )
    return None


def _fmt(mean, low, high) -> str:
    if math.isnan(mean):
        return "–"
    if math.isnan(low):
        return f"{mean:.3f}"
    return f"{mean:.3f} [{low:.3f}, {high:.3f}]"


def write_report(root: str | Path) -> Path:
    """Writes ``report.md`` and the figures into ``root``; returns the report's path."""
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"{root} is not a directory")
    runs = find_runs(root)
    if not runs:
        raise ValueError(f"{root}: no runs found (no */.hydra/config.yaml below it)")
    good = [r for r in runs if r.problem is None]
    variants = defaultdict(list)
    for run in good:
        variants[run.variant].append(run)
    lines = [
        f"# Report: {root}",
        "",
        f"{len(good)} of {len(runs)} runs intact; variants: "
        + ", ".join(f"`{v}` ({len(rs)} runs)" for v, rs in sorted(variants.items())),
        "",
    ]
    if is_comparison(good):
        lines += comparison_table(good, bootstrap_ci, _fmt)
    elif len(variants) != 2:
        lines += [
            f"**Note:** expected the two variants of the ablation (robot_only, paper); "
            f"found {sorted(variants)}.",
            "",
        ]
    if not is_comparison(good):
        lines += _metrics_table(variants) + _curve_figures(root, variants)
        lines += _trajectory_figure(root, variants)
    problems = [r for r in runs if r.problem]
    if problems:
        lines += ["## Runs left out", ""] + [f"- `{r.path}`: {r.problem}" for r in problems] + [""]
        for r in problems:
            log.warning("%s: %s", r.path, r.problem)
    path = root / "report.md"
    path.write_text("\n".join(lines))
    return path


def _metrics_table(variants: dict[str, list[Run]]) -> list[str]:
    names = sorted(variants)
    lines = [
        "## Final evaluation, mean [95% bootstrap CI] over seeds",
        "",
        "| metric | " + " | ".join(names) + " |",
        "|---|" + "---|" * len(names),
    ]
    with_pedestrians = any(
        m in r.summary for rs in variants.values() for r in rs for m in PEDESTRIAN_METRICS
    )
    for metric in METRICS + (PEDESTRIAN_METRICS if with_pedestrians else ()):
        cells = [_fmt(*bootstrap_ci([r.summary.get(metric) for r in variants[v]])) for v in names]
        lines.append(f"| {metric} | " + " | ".join(cells) + " |")
    return [*lines, "| seeds | " + " | ".join(str(len(variants[v])) for v in names) + " |", ""]


def _curve_figures(root: Path, variants: dict[str, list[Run]]) -> list[str]:
    """Figs. 7 and 8 over seeds, from each run's learning curves."""
    lines = []
    figures = (
        ("reward_curve", "report_reward.png", "frames", "episode reward", "Episode reward", 7),
        ("loss_curve", "report_loss.png", "updates", "Huber loss", "Loss", 8),
    )
    for attribute, name, xlabel, ylabel, what, figure in figures:
        curves = {
            v: [getattr(r, attribute) for r in rs if getattr(r, attribute) is not None]
            for v, rs in variants.items()
        }
        if not any(curves.values()):
            continue
        _plot_bands(
            curves,
            root / name,
            xlabel=xlabel,
            ylabel=ylabel,
            title=f"{what}, mean and 95% CI over seeds (cf. Fig. {figure})",
        )
        lines += [f"![{ylabel}]({name})", ""]
    return lines


def _trajectory_figure(root: Path, variants: dict[str, list[Run]]) -> list[str]:
    why_not = _plot_side_by_side(variants, root / "report_trajectories.png")
    if why_not is not None:
        return [f"No trajectory figure: {why_not}.", ""]
    return [
        "## Trajectories (cf. Fig. 6)",
        "",
        "Each variant's lowest seed on the first held-out episodes; a black cross marks an end "
        "on a collision (robot or follower), a dot any other end, a red cross the follower's "
        "first contact with an obstacle.",
        "",
        "![trajectories](report_trajectories.png)",
        "",
    ]


def main(argv=None) -> Path:
    parser = argparse.ArgumentParser(description="Report of a gdrl multirun directory.")
    parser.add_argument(
        "dir", type=Path, help="a multirun directory (outputs/multirun/train/<date>)"
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    with user_errors():
        path = write_report(args.dir)
    print(path.read_text())  # the CLI's output
    return path


if __name__ == "__main__":
    main()
