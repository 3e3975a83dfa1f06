"""Greedy evaluation on a fixed set of episodes, and the metrics of each episode and of the set.

Per episode (:class:`EpisodeResult`): outcome flags; steps and return; time to goal [s];
robot path length [m]; the global path's length [m] and SPL (success weighted by path length,
``success * L_path / max(L_driven, L_path)`` with ``L_path`` the planner's path); the smallest
clearance of the robot's footprint and of the follower's disc to any obstacle over the episode
[m]; the mean and largest absolute hitch angle [rad].

Clearances are read from the maps' distance field (centre of a body point's cell to the nearest
obstacle cell, less half a cell), so they are exact to within one grid cell and 0 on contact.
Follower collisions are measured the same way whatever reward the agent was trained with.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.envs import EnvBase, ExplorationType, TransformedEnv, set_exploration_type

from gdrl.sim.collision import transform_points

__all__ = [
    "EpisodeResult",
    "eval_payload",
    "guide_dog_env",
    "plot_results",
    "run_episodes",
    "summarize",
    "trajectory_records",
]


@dataclass
class EpisodeResult:
    """How one episode went. Collision flags count any contact during the episode, whether or not
    the reward in force ended the episode on it (``robot_only`` does not end on the follower's)."""

    episode: int
    steps: int
    episode_return: float
    success: bool
    robot_collision: bool
    follower_collision: bool
    timeout: bool
    time_to_goal_s: float | None = None
    path_length_m: float = math.nan
    shortest_path_m: float = math.nan
    spl: float = math.nan
    min_robot_clearance_m: float = math.nan
    min_follower_clearance_m: float = math.nan
    mean_abs_hitch_angle_rad: float = math.nan
    max_abs_hitch_angle_rad: float = math.nan
    follower_contact_step: int | None = None  # the step of the follower's first contact
    robot_xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)), repr=False)
    follower_xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)), repr=False)

    @property
    def outcome(self) -> str:
        if self.robot_collision:
            return "robot collision"
        if self.success:
            return "goal" + (", follower collided" if self.follower_collision else "")
        if self.follower_collision:
            return "follower collision"
        return "timeout"

    def row(self) -> dict:
        row = asdict(self)
        row.pop("robot_xy")
        row.pop("follower_xy")
        row["outcome"] = self.outcome
        return row


def guide_dog_env(env: EnvBase):
    """The GuideDogEnv inside ``env`` (under its transforms), or ``None`` for another simulator."""
    base = env.base_env if isinstance(env, TransformedEnv) else env
    return base if hasattr(base, "pool") and hasattr(base, "pair") else None


def _clearance(base, map_index: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """Smallest clearance [m] of world points ``(n, T, P, 2)`` on maps ``(n,)``: ``(n, T)``."""
    grids = base.pool.grids
    n, t, p, _ = points.shape
    index = map_index.repeat_interleave(t)
    distance = grids.lookup(grids.distance, index, points.reshape(n * t, p, 2), 0.0)
    clearance = (distance - grids.resolution / 2).clamp_min(0.0).amin(dim=-1)
    return clearance.reshape(n, t)


def run_episodes(env: EnvBase, policy, *, max_steps: int, episodes: torch.Tensor | None = None):
    """Runs world ``i`` of ``env`` on pool episode ``episodes[i]`` (default ``i``), greedily, to its
    first end. Returns one :class:`EpisodeResult` per world.

    Any TorchRL env works; without gdrl's ground truth (highway-env, say) a terminated episode
    counts as a (robot) collision and one that reaches the time limit as a success, and the
    geometric metrics are NaN.
    """
    n = env.batch_size[0]
    base = guide_dog_env(env)
    if episodes is None:
        episodes = torch.arange(n)
    start = None
    if base is not None:
        start = TensorDict(
            {"start_episode": episodes.reshape(n, 1).to(env.device)},
            batch_size=[n],
            device=env.device,
        )
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.reset(start)
        rollout = env.rollout(
            max_steps,
            policy,
            auto_reset=False,
            tensordict=td,
            break_when_any_done=False,
            break_when_all_done=True,
        )
    nxt = rollout["next"]
    done = nxt["done"][..., 0]
    length = rollout.shape[1]
    first_end = torch.where(done.any(1), done.float().argmax(1), length - 1)  # (n,)
    steps = torch.arange(length, device=done.device).unsqueeze(0)
    within = steps <= first_end.unsqueeze(1)  # the first episode of each world, (n, T)
    returns = (nxt["reward"][..., 0] * within).sum(1)
    last = nxt[torch.arange(n), first_end]
    ended = done.any(1)
    timeout = last["truncated"][:, 0] | ~ended if "truncated" in last.keys() else ~ended
    if base is None:
        robot_hit = last["terminated"][:, 0] & ended
        return [
            EpisodeResult(
                episode=i,
                steps=int(first_end[i]) + 1,
                episode_return=float(returns[i]),
                success=not bool(robot_hit[i]),
                robot_collision=bool(robot_hit[i]),
                follower_collision=False,
                timeout=bool(timeout[i]),
            )
            for i in range(n)
        ]

    robot_hit = (nxt["collision", "robot"][..., 0] & within).any(1)
    follower_contact = nxt["collision", "follower"][..., 0] & within
    follower_hit = follower_contact.any(1)
    follower_step = follower_contact.float().argmax(1) + 1  # steps count from 1, as ``steps``
    success = last["success"][:, 0]
    robot = torch.cat((rollout["robot_pose"][:, :1], nxt["robot_pose"]), dim=1)  # (n, T+1, 3)
    follower = torch.cat((rollout["follower_pose"][:, :1], nxt["follower_pose"]), dim=1)
    moved = (robot[:, 1:, :2] - robot[:, :-1, :2]).norm(dim=-1) * within
    path_length = moved.sum(1)
    episode_index = rollout["episode_index"][:, 0, 0]
    shortest = base.pool.path_length[episode_index]
    spl = success.float() * shortest / torch.maximum(path_length, shortest)
    map_index = base.pool.map_index[episode_index]
    # clearances over every pose of the episode, the start included: (n, T + 1)
    poses = torch.cat((torch.ones_like(within[:, :1]), within), dim=1)
    robot_points = transform_points(base.pair.robot_points, robot.reshape(-1, 3))
    follower_points = transform_points(base.pair.follower_points, follower.reshape(-1, 3))
    inf = torch.tensor(math.inf, device=done.device)

    def smallest_clearance(points):
        clearance = _clearance(base, map_index, points.reshape(n, length + 1, -1, 2))
        return torch.where(poses, clearance, inf).amin(1)

    robot_clear = smallest_clearance(robot_points)
    follower_clear = smallest_clearance(follower_points)
    hitch = nxt["hitch_angle"][..., 0].abs()
    mean_hitch = (hitch * within).sum(1) / within.sum(1)
    max_hitch = torch.where(within, hitch, 0.0).amax(1)
    dt = base.dt
    results = []
    for i in range(n):  # building records for a few dozen evaluation episodes, not the hot path
        k = int(first_end[i]) + 1
        results.append(
            EpisodeResult(
                episode=int(episode_index[i]),
                steps=k,
                episode_return=float(returns[i]),
                success=bool(success[i]),
                robot_collision=bool(robot_hit[i]),
                follower_collision=bool(follower_hit[i]),
                timeout=bool(timeout[i]),
                time_to_goal_s=k * dt if bool(success[i]) else None,
                path_length_m=float(path_length[i]),
                shortest_path_m=float(shortest[i]),
                spl=float(spl[i]),
                min_robot_clearance_m=float(robot_clear[i]),
                min_follower_clearance_m=float(follower_clear[i]),
                mean_abs_hitch_angle_rad=float(mean_hitch[i]),
                max_abs_hitch_angle_rad=float(max_hitch[i]),
                follower_contact_step=int(follower_step[i]) if bool(follower_hit[i]) else None,
                robot_xy=robot[i, : k + 1, :2].cpu().numpy(),
                follower_xy=follower[i, : k + 1, :2].cpu().numpy(),
            )
        )
    return results


def summarize(results: list[EpisodeResult]) -> dict:
    """Rates and means over the episodes (time to goal over the successful ones only)."""
    if not results:
        raise ValueError("no episodes to summarize")

    def mean(name, rows=results):
        values = [getattr(r, name) for r in rows]
        values = [
            v for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))
        ]
        return float(np.mean(values)) if values else None

    successes = [r for r in results if r.success]
    return {
        "episodes": len(results),
        "success_rate": mean("success"),
        # the goal reached with the follower never touching an obstacle (robot_only agents
        # reach the goal even when their follower collided: that episode is no success here)
        "safe_success_rate": float(
            np.mean([r.success and not r.follower_collision for r in results])
        ),
        "robot_collision_rate": mean("robot_collision"),
        "follower_collision_rate": mean("follower_collision"),
        "timeout_rate": mean("timeout"),
        "mean_return": mean("episode_return"),
        "mean_steps": mean("steps"),
        "mean_time_to_goal_s": mean("time_to_goal_s", successes) if successes else None,
        "mean_path_length_m": mean("path_length_m"),
        "spl": mean("spl"),
        "min_robot_clearance_m": mean("min_robot_clearance_m"),
        "min_follower_clearance_m": mean("min_follower_clearance_m"),
        "mean_abs_hitch_angle_rad": mean("mean_abs_hitch_angle_rad"),
        "max_abs_hitch_angle_rad": max(
            (
                r.max_abs_hitch_angle_rad
                for r in results
                if not math.isnan(r.max_abs_hitch_angle_rad)
            ),
            default=None,
        ),
    }


def eval_payload(summary: dict, results: list[EpisodeResult], *, trajectories: int) -> dict:
    """What ``eval.json`` holds: the summary, a row per episode, and the robot and follower paths
    of the first ``trajectories`` episodes (what ``gdrl.report`` draws side by side, Fig. 6)."""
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
            }
            for r in results[:trajectories]
            if len(r.robot_xy)
        ],
    }


def trajectory_records(payload: dict, label: str = ""):
    """The :class:`~gdrl.plotting.TrajectoryRecord` of each path an ``eval.json`` holds."""
    from gdrl.plotting import TrajectoryRecord

    return [
        TrajectoryRecord(
            t["episode"],
            t["robot_xy"],
            t["follower_xy"],
            t["outcome"],
            label,
            follower_contact=t.get("follower_contact_step"),
        )
        for t in payload.get("trajectories", [])
    ]


def plot_results(env: EnvBase, results: list[EpisodeResult], path, *, count: int, title: str):
    """Fig. 6 style picture of the first ``count`` episodes; ``None`` without gdrl ground truth."""
    from gdrl.plotting import TrajectoryRecord, plot_trajectories

    base = guide_dog_env(env)
    records = [
        TrajectoryRecord(
            r.episode,
            r.robot_xy,
            r.follower_xy,
            r.outcome,
            follower_contact=r.follower_contact_step,
        )
        for r in results[:count]
        if len(r.robot_xy)
    ]
    if base is None or not records:
        return None
    return plot_trajectories(base.pool, records, path, title=title)
