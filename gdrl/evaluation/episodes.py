"""Greedy evaluation on a fixed set of episodes, and the metrics of each episode.

Per episode (:class:`EpisodeResult`): outcome flags; steps and return; time to goal [s];
robot path length [m]; the global path's length [m] and SPL (success weighted by path length,
``success * L_path / max(L_driven, L_path)`` with ``L_path`` the planner's path); the smallest
clearance of the robot's footprint and of the follower's disc to any obstacle over the episode
[m]; the mean and largest absolute hitch angle [rad].

Clearances are read from the maps' distance field (centre of a body point's cell to the nearest
obstacle cell, less half a cell), so they are exact to within one grid cell and 0 on contact.
Follower collisions are measured the same way whatever reward the agent was trained with, and so
are the cane's (:func:`gdrl.safety.cane_contacts`, whatever ``env.collide_cane``). An episode is
scored by the one rule of :mod:`gdrl.safety`: a safe success reached the goal with no body
touching an obstacle or a person and no jackknife.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.envs import EnvBase, ExplorationType, set_exploration_type

from gdrl.envs.factory import guide_dog_env
from gdrl.envs.rewards import DISCOMFORT_DISTANCE
from gdrl.safety import cane_contacts
from gdrl.safety.people import people_metrics
from gdrl.sim.collision import transform_points

__all__ = [
    "PEDESTRIAN_METRICS",
    "SUMMARY_METRICS",
    "EpisodeResult",
    "TimedPolicy",
    "episode_success",
    "guide_dog_env",
    "outcome",
    "run_episodes",
]

# the rates and means of :func:`summarize`, in its order
PEDESTRIAN_METRICS = (
    "pedestrian_collision_rate",
    "pedestrian_collision_robot_rate",
    "pedestrian_collision_cane_rate",
    "pedestrian_collision_follower_rate",
    "pedestrian_at_fault_share",
    "intrusions_per_s",
    "min_pedestrian_distance_m",
    "discomfort_rate",
)
SUMMARY_METRICS = (
    "success_rate",
    "safe_success_rate",
    "robot_collision_rate",
    "follower_collision_rate",
    "cane_collision_rate",
    "jackknife_rate",
    "timeout_rate",
    "mean_return",
    "mean_steps",
    "mean_time_to_goal_s",
    "mean_path_length_m",
    "spl",
    "min_robot_clearance_m",
    "min_follower_clearance_m",
    "mean_abs_hitch_angle_rad",
    "max_abs_hitch_angle_rad",
)


class TimedPolicy:
    """``policy`` with the wall time of its calls; one call decides for every world at once, so
    :attr:`ms_per_step` is the decision time of a batched step (on the CPU; an accelerator's
    asynchronous work is not waited for)."""

    def __init__(self, policy) -> None:
        self.policy = policy
        self.seconds = 0.0
        self.calls = 0

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        start = time.perf_counter()
        out = self.policy(td)
        self.seconds += time.perf_counter() - start
        self.calls += 1
        return out

    @property
    def ms_per_step(self) -> float:
        return 1000 * self.seconds / max(self.calls, 1)


def episode_success(step: TensorDictBase) -> torch.Tensor:
    """Per step ``(..., )`` bool: whether an episode that ends there succeeded. gdrl's
    ``success`` (the goal reached, the follower unhurt where the reward ends on it); for another
    simulator (highway-env), an episode that was not terminated, i.e. reached its time limit."""
    if "success" in step.keys():
        return step["success"][..., 0]
    return ~step["terminated"][..., 0]


def outcome(
    *,
    robot_collision: bool,
    success: bool,
    follower_collision: bool,
    jackknife: bool = False,
    cane_collision: bool = False,
    pedestrian_collision: bool | None = False,
) -> str:
    """How an episode ended, in words (the labels of plots and tables): its end, then the first
    contact of the follower's side that did not end it."""
    if robot_collision:
        return "robot collision"
    hurts = (
        (follower_collision, "follower collided", "follower collision"),
        (bool(pedestrian_collision), "touched a person", "pedestrian collision"),
        (cane_collision, "cane touched", "cane collision"),
        (jackknife, "jackknifed", "jackknife"),
    )
    hurt = next(((during, end) for raised, during, end in hurts if raised), None)
    if success:
        return "goal" if hurt is None else f"goal, {hurt[0]}"
    return "timeout" if hurt is None else hurt[1]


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
    jackknife: bool = False  # the hitch angle passed robot.max_hitch_angle during the episode
    cane_collision: bool = False  # the cane touched an obstacle or a person (whatever collide_cane)
    # with pedestrians (None / NaN without): a pedestrian touched, the smallest gap to one [m],
    # the share of steps with one within the discomfort distance (0.2 m)
    pedestrian_collision: bool | None = None
    min_pedestrian_distance_m: float = math.nan
    discomfort_rate: float = math.nan
    # with pedestrians: which body touched one, whether the pair's move closed the gap at the
    # first contact, and entries into a person's personal space (0.5 m) per second
    pedestrian_collision_robot: bool | None = None
    pedestrian_collision_cane: bool | None = None
    pedestrian_collision_follower: bool | None = None
    pedestrian_at_fault: bool | None = None
    intrusions_per_s: float = math.nan
    # the pool episode's scenario and difficulty (gdrl.world.difficulty), where the env has them
    scenario: str | None = None
    difficulty: int | None = None
    sharp_turns: int | None = None
    narrowest_m: float = math.nan
    shield_interventions: int | None = None  # steps a shield replaced the policy's action
    robot_xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)), repr=False)
    follower_xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)), repr=False)
    pedestrian_xy: np.ndarray | None = field(default=None, repr=False)  # (T + 1, N, 2)

    @property
    def outcome(self) -> str:
        return outcome(
            robot_collision=self.robot_collision,
            success=self.success,
            follower_collision=self.follower_collision,
            jackknife=self.jackknife,
            cane_collision=self.cane_collision,
            pedestrian_collision=self.pedestrian_collision,
        )

    def row(self) -> dict:
        paths = ("robot_xy", "follower_xy", "pedestrian_xy")
        row = {k: v for k, v in asdict(self).items() if k not in paths}
        row["outcome"] = self.outcome
        return row

    def record(self, label: str = ""):
        """The episode as a :class:`~gdrl.plotting.TrajectoryRecord` to draw or animate."""
        from gdrl.plotting import TrajectoryRecord

        return TrajectoryRecord(
            self.episode,
            self.robot_xy,
            self.follower_xy,
            self.outcome,
            label,
            self.follower_contact_step,
            self.pedestrian_xy,
        )


def _clearance(base, map_index: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """Smallest clearance [m] of world points ``(n, T, P, 2)`` on maps ``(n,)``: ``(n, T)``."""
    grids = base.pool.grids
    n, t, p, _ = points.shape
    index = map_index.repeat_interleave(t)
    distance = grids.lookup(grids.distance, index, points.reshape(n * t, p, 2), 0.0)
    clearance = (distance - grids.resolution / 2).clamp_min(0.0).amin(dim=-1)
    return clearance.reshape(n, t)


def _rollout(env: EnvBase, policy, max_steps: int, episodes: torch.Tensor | None):
    """World ``i`` from pool episode ``episodes[i]`` (gdrl's env), greedy, until all are done."""
    n = env.batch_size[0]
    start = None
    if guide_dog_env(env) is not None:
        episodes = torch.arange(n) if episodes is None else episodes
        start = TensorDict(
            {"start_episode": episodes.reshape(n, 1).to(env.device)},
            batch_size=[n],
            device=env.device,
        )
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        return env.rollout(
            max_steps,
            policy,
            auto_reset=False,
            tensordict=env.reset(start),
            break_when_any_done=False,
            break_when_all_done=True,
        )


def run_episodes(env: EnvBase, policy, *, max_steps: int, episodes: torch.Tensor | None = None):
    """Runs world ``i`` of ``env`` on pool episode ``episodes[i]`` (default ``i``), greedily, to its
    first end. Returns one :class:`EpisodeResult` per world.

    Any TorchRL env works; without gdrl's ground truth (highway-env, say) a terminated episode
    counts as a (robot) collision and one that reaches the time limit as a success
    (:func:`episode_success`), and the geometric metrics are NaN.
    """
    rollout = _rollout(env, policy, max_steps, episodes)
    n, length = rollout.shape[:2]
    nxt = rollout["next"]
    done = nxt["done"][..., 0]
    first_end = torch.where(done.any(1), done.float().argmax(1), length - 1)  # (n,)
    steps = torch.arange(length, device=done.device).unsqueeze(0)
    within = steps <= first_end.unsqueeze(1)  # the first episode of each world, (n, T)
    last = nxt[torch.arange(n), first_end]
    ended = done.any(1)
    common = {
        "steps": first_end + 1,
        "episode_return": (nxt["reward"][..., 0] * within).sum(1),
        "success": episode_success(last),
        "timeout": last["truncated"][:, 0] | ~ended if "truncated" in last.keys() else ~ended,
    }
    base = guide_dog_env(env)
    if base is None:
        common["robot_collision"] = ~common["success"]
        common["follower_collision"] = torch.zeros_like(ended)
        return [EpisodeResult(episode=i, **_host(common, i)) for i in range(n)]
    return _guide_dog_results(base, rollout, within, common)


def _host(columns: dict[str, torch.Tensor], i: int) -> dict:
    """Row ``i`` of per-episode tensors as Python numbers."""
    return {k: v[i].item() if v.dtype != torch.bool else bool(v[i]) for k, v in columns.items()}


def _guide_dog_results(base, rollout, within, common) -> list[EpisodeResult]:
    """Per-episode results with gdrl's ground truth: collisions, SPL, clearances, hitch angles."""
    nxt = rollout["next"]
    n = within.shape[0]
    follower_contact = nxt["collision", "follower"][..., 0] & within
    robot = torch.cat((rollout["robot_pose"][:, :1], nxt["robot_pose"]), dim=1)  # (n, T+1, 3)
    follower = torch.cat((rollout["follower_pose"][:, :1], nxt["follower_pose"]), dim=1)
    episode_index = rollout["episode_index"][:, 0, 0]
    crowd = None
    if "pedestrian_pose" in rollout.keys():
        crowd = torch.cat((rollout["pedestrian_pose"][:, :1], nxt["pedestrian_pose"]), dim=1)
    columns = dict(common)
    columns.update(
        robot_collision=(nxt["collision", "robot"][..., 0] & within).any(1),
        follower_collision=follower_contact.any(1),
        jackknife=(nxt["collision", "jackknife"][..., 0] & within).any(1)
        if ("collision", "jackknife") in nxt.keys(True)
        else torch.zeros_like(within[:, 0]),
        **_path_metrics(base, robot, within, episode_index, columns["success"]),
        **_clearances(base, robot, follower, within, episode_index),
        **_hitch_metrics(nxt["hitch_angle"][..., 0].abs(), within),
        cane_collision=_cane_collisions(base, nxt, within, episode_index),
        **(_pedestrian_metrics(nxt, within) if "pedestrian_clearance" in nxt.keys() else {}),
        **({} if crowd is None else _crowd_metrics(base, robot, follower, crowd, within)),
    )
    if crowd is not None:  # the cane's contacts with people too
        columns["cane_collision"] = columns["cane_collision"] | columns["pedestrian_collision_cane"]
    contact_step = follower_contact.float().argmax(1) + 1  # steps count from 1, as ``steps``
    columns.update(_difficulty(base.pool, episode_index))
    if "shielded" in rollout.keys():  # a shielded policy (gdrl.shield)
        columns["shield_interventions"] = (rollout["shielded"][..., 0] & within).sum(1)
    results = []
    for i in range(n):  # building records for a few dozen evaluation episodes, not the hot path
        row = _host(columns, i)
        k = row["steps"]
        if base.pool.scenario:
            row["scenario"] = base.pool.scenario[int(episode_index[i])]
        results.append(
            EpisodeResult(
                episode=int(episode_index[i]),
                time_to_goal_s=k * base.dt if row["success"] else None,
                follower_contact_step=int(contact_step[i]) if row["follower_collision"] else None,
                robot_xy=robot[i, : k + 1, :2].cpu().numpy(),
                follower_xy=follower[i, : k + 1, :2].cpu().numpy(),
                pedestrian_xy=None if crowd is None else crowd[i, : k + 1, :, :2].cpu().numpy(),
                **row,
            )
        )
    return results


def _difficulty(pool, episode_index) -> dict[str, torch.Tensor]:
    """Each episode's difficulty, sharp turns and narrowest passage, where the pool has them."""
    if pool.difficulty is None:
        return {}
    return {
        "difficulty": pool.difficulty[episode_index],
        "sharp_turns": pool.sharp_turns[episode_index],
        "narrowest_m": pool.narrowest[episode_index],
    }


def _path_metrics(base, robot, within, episode_index, success) -> dict[str, torch.Tensor]:
    """Driven path length, the global path's length and SPL, ``(n,)`` each."""
    moved = (robot[:, 1:, :2] - robot[:, :-1, :2]).norm(dim=-1) * within
    path_length = moved.sum(1)
    shortest = base.pool.path_length[episode_index]
    spl = success.float() * shortest / torch.maximum(path_length, shortest)
    return {"path_length_m": path_length, "shortest_path_m": shortest, "spl": spl}


def _clearances(base, robot, follower, within, episode_index) -> dict[str, torch.Tensor]:
    """The smallest clearance of each body over every pose of the episode, the start included."""
    n, poses_per_world = robot.shape[:2]
    map_index = base.pool.map_index[episode_index]
    poses = torch.cat((torch.ones_like(within[:, :1]), within), dim=1)  # (n, T + 1)

    def smallest(body_points, trajectory):
        points = transform_points(body_points, trajectory.reshape(-1, 3))
        clearance = _clearance(base, map_index, points.reshape(n, poses_per_world, -1, 2))
        return torch.where(poses, clearance, math.inf).amin(1)

    return {
        "min_robot_clearance_m": smallest(base.pair.robot_points, robot),
        "min_follower_clearance_m": smallest(base.pair.follower_points, follower),
    }


def _cane_collisions(base, nxt, within, episode_index) -> torch.Tensor:
    """``(n,)``: whether the cane touched an obstacle at any step of the episode (a person it
    touched is ``pedestrian_collision_cane``, :func:`_crowd_metrics`)."""
    n, t = within.shape
    state = torch.cat((nxt["robot_pose"], nxt["follower_pose"][..., 2:]), dim=-1).reshape(n * t, 4)
    map_index = base.pool.map_index[episode_index].repeat_interleave(t)
    person = None if base.follower.rigid else nxt["follower_pose"][..., :2].reshape(n * t, 2)
    contact = cane_contacts(base.pair, base.pool.grids, map_index, state, follower_xy=person)
    return (contact["obstacle"].reshape(n, t) & within).any(1)


def _crowd_metrics(base, robot, follower, crowd, within) -> dict[str, torch.Tensor]:
    """:func:`gdrl.safety.people.people_metrics` of the episodes, from the start on."""
    states = torch.cat((robot, follower[..., 2:]), dim=-1)  # (n, T + 1, 4)
    radii = base.crowd.radius  # the episode's people: no reset since
    return people_metrics(base.pair, states, crowd[..., :2], radii, within, base.dt)


def _hitch_metrics(hitch: torch.Tensor, within: torch.Tensor) -> dict[str, torch.Tensor]:
    """Mean and largest absolute hitch angle [rad] of each episode, from ``(n, T)`` angles."""
    return {
        "mean_abs_hitch_angle_rad": (hitch * within).sum(1) / within.sum(1),
        "max_abs_hitch_angle_rad": torch.where(within, hitch, 0.0).amax(1),
    }


def _pedestrian_metrics(nxt, within: torch.Tensor) -> dict[str, torch.Tensor]:
    """With pedestrians: whether the robot or follower touched one, the smallest gap [m] to any,
    and the share of steps with one within the discomfort distance, ``(n,)`` each."""
    gap = nxt["pedestrian_clearance"][..., 0]
    close = (gap < DISCOMFORT_DISTANCE) & within
    return {
        "pedestrian_collision": (nxt["collision", "pedestrian"][..., 0] & within).any(1),
        "min_pedestrian_distance_m": torch.where(within, gap, math.inf).amin(1),
        "discomfort_rate": close.sum(1) / within.sum(1),
    }
