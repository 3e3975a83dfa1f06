"""The training metrics of one collected batch, as a pure function of it."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase

from gdrl.evaluation import episode_success

__all__ = ["batch_metrics", "env_seconds"]


def _mean(values: torch.Tensor) -> float | None:
    return float(values.float().mean()) if values.numel() else None


def batch_metrics(data: TensorDictBase) -> dict[str, float | None]:
    """``train/...`` metrics of a collector batch ``(B, T)``; ``None`` where no episode ended.

    ``episode_reward`` needs TorchRL's ``RewardSum``; the collision rates and reward terms are
    there when the env has gdrl's ground truth.
    """
    nxt = data["next"]
    done = nxt["done"][..., 0]
    metrics = {
        "train/episode_reward": _mean(nxt["episode_reward"][..., 0][done]),
        "train/success": _mean(episode_success(nxt)[done]),
    }
    if ("collision", "jackknife") in nxt.keys(True):
        metrics["train/robot_collision"] = _mean(nxt["collision", "robot"][..., 0][done])
        metrics["train/follower_collision_per_step"] = _mean(nxt["collision", "follower"])
        metrics["train/jackknife_per_step"] = _mean(nxt["collision", "jackknife"])
    for name, value in nxt.get("reward_terms", {}).items():
        metrics[f"train/reward_terms/{name}"] = float(value.mean())
    return metrics


def env_seconds(data: TensorDictBase) -> float:
    """Seconds the simulator spent on a collected batch ``(B, T)``, from TorchRL's ``Timer``
    (each world of a step carries the same time; resets are timed at the root)."""
    first = data[0] if data.batch_dims > 1 else data
    return float(first["next", "time_step"].sum() + first["time_reset"].sum())
