"""What a finished run leaves in its directory: ``eval.json`` (the held-out summary, every
episode, the paths drawn in Fig. 6 and the learning curves, so the report needs no logger's
files), ``episode_reward.png`` (cf. Fig. 7), ``loss.png`` (cf. Fig. 8) and ``trajectories.png``."""

from __future__ import annotations

import json
from pathlib import Path

from torchrl.envs import EnvBase

from gdrl.evaluation import EpisodeResult, eval_payload, plot_results
from gdrl.plotting import plot_curve
from gdrl.training.state import LearningCurves

__all__ = ["write_artifacts"]


def write_artifacts(
    run_dir: Path,
    *,
    summary: dict,
    results: list[EpisodeResult],
    curves: LearningCurves,
    eval_env: EnvBase,
    plot_episodes: int,
    title: str,
) -> None:
    payload = eval_payload(summary, results, trajectories=plot_episodes)
    payload["curves"] = curves.as_dict()
    (run_dir / "eval.json").write_text(json.dumps(payload, indent=2))
    if curves.frames:
        plot_curve(
            curves.frames,
            curves.episode_reward,
            run_dir / "episode_reward.png",
            xlabel="frames",
            ylabel="episode reward",
            title="Episode reward (cf. Fig. 7)",
        )
    if curves.updates:
        plot_curve(
            curves.updates,
            curves.loss,
            run_dir / "loss.png",
            xlabel="updates",
            ylabel="Huber loss",
            title="Loss (cf. Fig. 8)",
        )
    plot_results(eval_env, results, run_dir / "trajectories.png", count=plot_episodes, title=title)


def summary_table(summary: dict, wall_seconds: float) -> str:
    """The few lines ``gdrl.train`` prints at its end: the held-out evaluation's success,
    collisions, SPL and time to goal, and how long the run took."""

    def rate(key):
        value = summary.get(key)
        return "-" if value is None else f"{100 * value:.1f}%"

    def number(key, spec, unit=""):
        value = summary.get(key)
        return "-" if value is None else f"{value:{spec}}{unit}"

    minutes, seconds = divmod(round(wall_seconds), 60)
    rows = [
        ("success", rate("success_rate")),
        ("safe success", rate("safe_success_rate")),
        ("robot collisions", rate("robot_collision_rate")),
        ("follower collisions", rate("follower_collision_rate")),
        ("cane collisions", rate("cane_collision_rate")),
        ("jackknifes", rate("jackknife_rate")),
        ("SPL", number("spl", ".3f")),
        ("time to goal", number("mean_time_to_goal_s", ".1f", " s")),
        (
            "wall clock",
            f"{minutes}:{seconds:02d} (training loop {summary.get('train_seconds', 0):.0f} s)",
        ),
    ]
    if summary.get("time_limit_reached"):
        rows.append(("frames", f"{summary.get('frames')} (time_limit_min reached)"))
    if summary.get("selected_frames") is not None:  # eval.select=best
        score = summary.get("selected_validation_score")
        rows.append(("snapshot", f"{summary['selected_frames']} frames (validation {score:.3f})"))
    title = (
        f"held-out evaluation: {summary.get('episodes', '?')} episodes, "
        f"scenario={summary.get('scenario', '?')}, reward={summary.get('reward', '?')}"
    )
    width = max(len(name) for name, _ in rows)
    return "\n".join([title, *(f"  {name:<{width}}  {value}" for name, value in rows)])


def trim_scalar_logs(run_dir: Path, frames: int) -> int:
    """Drops the rows past ``frames`` from the CSV logger's files under ``run_dir``
    (``*/scalars/**/*.csv``, ``step,value`` rows): what a killed run logged after its last
    checkpoint, which the resumed run logs again (TorchRL's ``CSVLogger`` appends to its files and
    knows nothing of a resume). Returns how many rows went."""
    dropped = 0
    for path in Path(run_dir).glob("*/scalars/**/*.csv"):
        rows = path.read_text().splitlines()
        kept = [row for row in rows if row and int(float(row.split(",", 1)[0])) <= frames]
        if len(kept) < len(rows):
            dropped += len(rows) - len(kept)
            tmp = path.with_suffix(".csv.tmp")
            tmp.write_text("".join(f"{row}\n" for row in kept))
            tmp.replace(path)
    return dropped
