"""Greedy evaluation on a fixed set of episodes, and the metrics of each episode and of the set."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.envs import EnvBase, ExplorationType, set_exploration_type

__all__ = ["EpisodeResult", "run_episodes", "summarize"]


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
    robot_xy: np.ndarray = field(repr=False)
    follower_xy: np.ndarray = field(repr=False)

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


def run_episodes(env: EnvBase, policy, *, max_steps: int, episodes: torch.Tensor | None = None):
    """Runs world ``i`` of ``env`` on pool episode ``episodes[i]`` (default ``i``), greedily, to its
    first end. Returns one :class:`EpisodeResult` per world.

    Any TorchRL env works; without gdrl's ground truth (highway-env, say) a terminated episode
    counts as a (robot) collision and one that reaches the time limit as a success.
    """
    n = env.batch_size[0]
    guide_dog = "episode_index" in env.observation_spec.keys()
    if episodes is None:
        episodes = torch.arange(n)
    start = None
    if guide_dog:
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
    steps = torch.arange(length).unsqueeze(0)
    within = steps <= first_end.unsqueeze(1)  # the first episode of each world
    returns = (nxt["reward"][..., 0] * within).sum(1)
    last = nxt[torch.arange(n), first_end]
    ended = done.any(1)
    timeout = last["truncated"][:, 0] | ~ended if "truncated" in last.keys() else ~ended
    if guide_dog:
        robot_hit = (nxt["collision", "robot"][..., 0] & within).any(1)
        follower_hit = (nxt["collision", "follower"][..., 0] & within).any(1)
        success = last["success"][:, 0]
    else:
        robot_hit = last["terminated"][:, 0] & ended
        follower_hit = torch.zeros_like(robot_hit)
        success = ~robot_hit
    empty = np.zeros((0, 2))
    results = []
    for i in range(n):  # building records for a few dozen evaluation episodes, not the hot path
        k = int(first_end[i]) + 1
        robot_xy = follower_xy = empty
        if guide_dog:
            robot_xy = torch.cat((rollout["robot_pose"][i, :1, :2], nxt["robot_pose"][i, :k, :2]))
            follower_xy = torch.cat(
                (rollout["follower_pose"][i, :1, :2], nxt["follower_pose"][i, :k, :2])
            )
            robot_xy, follower_xy = robot_xy.cpu().numpy(), follower_xy.cpu().numpy()
        results.append(
            EpisodeResult(
                episode=int(rollout["episode_index"][i, 0, 0]) if guide_dog else i,
                steps=k,
                episode_return=float(returns[i]),
                success=bool(success[i]),
                robot_collision=bool(robot_hit[i]),
                follower_collision=bool(follower_hit[i]),
                timeout=bool(timeout[i]),
                robot_xy=robot_xy,
                follower_xy=follower_xy,
            )
        )
    return results


def summarize(results: list[EpisodeResult]) -> dict:
    """Rates over the episodes and the mean return."""
    if not results:
        raise ValueError("no episodes to summarize")

    def rate(name):
        return float(np.mean([getattr(r, name) for r in results]))

    return {
        "episodes": len(results),
        "success_rate": rate("success"),
        "robot_collision_rate": rate("robot_collision"),
        "follower_collision_rate": rate("follower_collision"),
        "timeout_rate": rate("timeout"),
        "mean_return": float(np.mean([r.episode_return for r in results])),
        "mean_steps": float(np.mean([r.steps for r in results])),
    }
