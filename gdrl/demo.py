"""A scripted rollout that writes a Fig. 6 style picture: ``python -m gdrl.demo [overrides]``.

It exercises the whole world (scenario, kinematics, LiDAR, collisions, targets, reward) with
:class:`gdrl.policies.PursuitPolicy`, which ignores obstacles and the follower: its pictures show
why the follower needs the agent's attention (it cuts inside every turn).
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import hydra
import torch
from omegaconf import DictConfig

from gdrl.envs.factory import env_kwargs_from_config
from gdrl.envs.guide_dog import GuideDogEnv
from gdrl.plotting import TrajectoryRecord, plot_trajectories
from gdrl.policies import PursuitPolicy

log = logging.getLogger(__name__)


def outcome_of(final, follower_hit_any: bool) -> str:
    """How an episode ended, from its last ``next`` step."""
    if bool(final["collision", "robot"]):
        return "robot collision"
    if bool(final["success"]):
        return "goal" + (", follower collided on the way" if follower_hit_any else "")
    if bool(final["collision", "follower"]):
        return "follower collision"
    return "timeout"


def run_demo(cfg: DictConfig, out_dir: Path) -> dict:
    """Rolls ``cfg.episodes`` worlds to their first episode end; writes the picture and a summary."""
    kwargs = env_kwargs_from_config(cfg.env, cfg.get("reward"))
    kwargs["batch_size"] = [int(cfg.episodes)]
    kwargs["observation"] = "vector"  # the picture needs no frames
    env = GuideDogEnv(**kwargs)
    policy = PursuitPolicy(env.action_set)
    with torch.no_grad():
        rollout = env.rollout(int(cfg.max_steps), policy, break_when_any_done=False)
    done = rollout["next", "done"].squeeze(-1)  # (B, T)
    records, summary = [], []
    for world in range(rollout.shape[0]):  # a handful of plotted episodes, not the hot path
        ends = torch.nonzero(done[world]).flatten()
        last = int(ends[0]) if len(ends) else rollout.shape[1] - 1
        steps = rollout[world, : last + 1]
        robot = torch.cat((steps[:1]["robot_pose"][:, :2], steps["next", "robot_pose"][:, :2]))
        follower = torch.cat(
            (steps[:1]["follower_pose"][:, :2], steps["next", "follower_pose"][:, :2])
        )
        final = steps[-1]["next"]
        follower_hits = int(steps["next", "collision", "follower"].sum())
        outcome = outcome_of(final, follower_hits > 0)
        episode = int(steps[0]["episode_index"])
        records.append(TrajectoryRecord(episode, robot.numpy(), follower.numpy(), outcome))
        summary.append(
            {
                "episode": episode,
                "steps": last + 1,
                "outcome": outcome,
                "return": float(steps["next", "reward"].sum()),
                "follower_collision_steps": follower_hits,
                "max_abs_hitch_angle_rad": float(steps["next", "hitch_angle"].abs().max()),
            }
        )
    picture = plot_trajectories(
        env.pool,
        records,
        out_dir / "trajectories.png",
        title=f"scripted pursuit policy, scenario={cfg.env.scenario}: robot (yellow), follower (red)",
    )
    (out_dir / "demo.json").write_text(json.dumps(summary, indent=2))
    log.info("wrote %s", picture)
    for row in summary:
        log.info("episode %(episode)d: %(outcome)s after %(steps)d steps, return %(return).2f", row)
    return {"picture": str(picture), "episodes": summary}


@hydra.main(version_base="1.3", config_path="../conf", config_name="demo")
def main(cfg: DictConfig) -> None:
    out_dir = Path(hydra.core.hydra_config.HydraConfig.get().runtime.output_dir)
    run_demo(cfg, out_dir)


if __name__ == "__main__":
    main()
