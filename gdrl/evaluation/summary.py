"""Summaries of evaluation episodes: rates and means, per difficulty level, and ``eval.json``."""

from __future__ import annotations

import math

import numpy as np
from torchrl.envs import EnvBase

from gdrl.envs.factory import guide_dog_env
from gdrl.evaluation.episodes import EpisodeResult
from gdrl.safety import safe_success_rate
from gdrl.world.difficulty import LEVELS

__all__ = ["by_difficulty", "eval_payload", "plot_results", "summarize", "trajectory_records"]


def summarize(results: list[EpisodeResult]) -> dict:
    """Rates and means over the episodes (time to goal over the successful ones only); the keys
    are :data:`SUMMARY_METRICS` and ``episodes``."""
    if not results:
        raise ValueError("no episodes to summarize")

    def mean(name, rows=results):
        values = [getattr(r, name) for r in rows]
        values = [
            v for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))
        ]
        return float(np.mean(values)) if values else None

    successes = [r for r in results if r.success]
    hitch = [
        r.max_abs_hitch_angle_rad for r in results if not math.isnan(r.max_abs_hitch_angle_rad)
    ]
    summary = {
        "episodes": len(results),
        "success_rate": mean("success"),
        "safe_success_rate": safe_success_rate(results),
        "robot_collision_rate": mean("robot_collision"),
        "follower_collision_rate": mean("follower_collision"),
        "cane_collision_rate": mean("cane_collision"),
        "jackknife_rate": mean("jackknife"),
        "timeout_rate": mean("timeout"),
        "mean_return": mean("episode_return"),
        "mean_steps": mean("steps"),
        "mean_time_to_goal_s": mean("time_to_goal_s", successes) if successes else None,
        "mean_path_length_m": mean("path_length_m"),
        "spl": mean("spl"),
        "min_robot_clearance_m": mean("min_robot_clearance_m"),
        "min_follower_clearance_m": mean("min_follower_clearance_m"),
        "mean_abs_hitch_angle_rad": mean("mean_abs_hitch_angle_rad"),
        "max_abs_hitch_angle_rad": max(hitch, default=None),
    }
    if any(r.pedestrian_collision is not None for r in results):  # a world with pedestrians
        summary.update(
            pedestrian_collision_rate=mean("pedestrian_collision"),
            min_pedestrian_distance_m=min(r.min_pedestrian_distance_m for r in results),
            discomfort_rate=mean("discomfort_rate"),
            pedestrian_collision_robot_rate=mean("pedestrian_collision_robot"),
            pedestrian_collision_cane_rate=mean("pedestrian_collision_cane"),
            pedestrian_collision_follower_rate=mean("pedestrian_collision_follower"),
            pedestrian_at_fault_share=mean("pedestrian_at_fault", _touched_people(results)),
            intrusions_per_s=mean("intrusions_per_s"),
        )
    if any(r.shield_interventions is not None for r in results):  # a shielded policy
        summary["shield_interventions_per_episode"] = mean("shield_interventions")
    return summary


def _touched_people(results: list[EpisodeResult]) -> list[EpisodeResult]:
    """The episodes in which a body of the pair, the cane included, touched a person."""
    bodies = ("robot", "cane", "follower")
    return [r for r in results if any(getattr(r, f"pedestrian_collision_{b}") for b in bodies)]


def eval_payload(summary: dict, results: list[EpisodeResult], *, trajectories: int) -> dict:
    """What ``eval.json`` holds: the summary, a row per episode, and the robot and follower paths
    of the first ``trajectories`` episodes (what ``gdrl.report`` draws side by side, Fig. 6).
    Training adds its learning curves (``curves``)."""
    return {
        "summary": summary,
        "episodes": [r.row() for r in results],
        "trajectories": [
            {
                "episode": r.episode,
                "outcome": r.outcome,
                "follower_contact_step": r.follower_contact_step,
                "robot_xy": np.round(r.robot_xy, 4).tolist(),
                "follower_xy": np.round(r.follower_xy, 4).tolist(),
                **(
                    {"pedestrian_xy": np.round(r.pedestrian_xy, 4).tolist()}
                    if r.pedestrian_xy is not None
                    else {}
                ),
            }
            for r in results[:trajectories]
            if len(r.robot_xy)
        ],
    }


def trajectory_records(payload: dict, label: str = ""):
    """The :class:`~gdrl.plotting.TrajectoryRecord` of each path an ``eval.json`` holds."""
    from gdrl.plotting import TrajectoryRecord

    return [TrajectoryRecord.from_payload(t, label) for t in payload.get("trajectories", [])]


def plot_results(env: EnvBase, results: list[EpisodeResult], path, *, count: int, title: str):
    """Fig. 6 style picture of the first ``count`` episodes; ``None`` without gdrl ground truth."""
    from gdrl.plotting import plot_trajectories

    base = guide_dog_env(env)
    records = [r.record() for r in results[:count] if len(r.robot_xy)]
    if base is None or not records:
        return None
    return plot_trajectories(base.pool, records, path, title=title)


def by_difficulty(results: list[EpisodeResult]) -> dict[str, dict]:
    """Episodes, success and safe success per difficulty level (:data:`LEVELS`) present."""
    out = {}
    for level, name in enumerate(LEVELS):
        rows = [r for r in results if r.difficulty == level]
        if rows:
            out[name] = {
                "episodes": len(rows),
                "success_rate": float(np.mean([r.success for r in rows])),
                "safe_success_rate": safe_success_rate(rows),
            }
    return out
