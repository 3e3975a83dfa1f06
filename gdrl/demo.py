"""A scripted rollout that writes a Fig. 6 style picture: ``python -m gdrl.demo [overrides]``.

It exercises the whole world (scenario, kinematics, LiDAR, collisions, targets, reward) with
:class:`gdrl.baselines.PursuitPolicy`, which ignores obstacles and the follower: its pictures show
why the follower needs the agent's attention (it cuts inside every turn). The policy runs through
the same evaluation as a trained agent (:func:`gdrl.evaluation.run_episodes`), so ``eval.json``
has the same metrics; ``demo.json`` is its row per episode.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import hydra
from omegaconf import DictConfig

from gdrl.baselines import PursuitPolicy
from gdrl.cli import one_line_composition_errors, user_errors
from gdrl.envs.factory import make_env
from gdrl.evaluation import eval_payload, plot_results, run_episodes, summarize

__all__ = ["main", "run_demo"]

log = logging.getLogger(__name__)


def run_demo(cfg: DictConfig, out_dir: Path) -> dict:
    """Rolls ``cfg.episodes`` worlds to their first episode end; writes the picture and summaries."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    # the picture needs no frames: the vector observation is the cheapest
    env = make_env(cfg, batch_size=[int(cfg.episodes)], observation="vector")
    results = run_episodes(env, PursuitPolicy(env.action_set), max_steps=int(cfg.max_steps))
    summary = summarize(results)
    payload = eval_payload(summary, results, trajectories=len(results))
    (out_dir / "eval.json").write_text(json.dumps(payload, indent=2))
    (out_dir / "demo.json").write_text(json.dumps(payload["episodes"], indent=2))
    picture = plot_results(
        env,
        results,
        out_dir / "trajectories.png",
        count=len(results),
        title=f"scripted pursuit policy, scenario={cfg.env.scenario}: robot (yellow), follower (red)",
    )
    log.info("wrote %s", picture)
    for r in results:
        log.info(
            "episode %d: %s after %d steps, return %.2f",
            r.episode,
            r.outcome,
            r.steps,
            r.episode_return,
        )
    return {"picture": str(picture), "summary": summary, "episodes": payload["episodes"]}


one_line_composition_errors()  # an override Hydra cannot compose: one line, exit 2


@hydra.main(version_base="1.3", config_path="../conf", config_name="demo")
def main(cfg: DictConfig) -> None:
    with user_errors():
        if cfg.policy != "pursuit":
            raise ValueError(f"policy: unknown policy {cfg.policy!r}; choose pursuit")
        out_dir = Path(hydra.core.hydra_config.HydraConfig.get().runtime.output_dir)
        run_demo(cfg, out_dir)


if __name__ == "__main__":
    main()
