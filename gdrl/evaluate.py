"""Evaluating a trained agent: ``python -m gdrl.evaluate checkpoint=PATH [env.KEY=VALUE] eval.episodes=N``.

The checkpoint's config rebuilds the env, reward and network; ``env.*`` overrides from the
command line are applied on top of it, so one agent can be evaluated on another scenario or a
ROS map with a fixed start and goal. Writes ``eval.json`` (summary and every episode),
``trajectories.png`` and, for ``eval.animate=[...]``, an animation of each chosen episode into the
run directory, and prints a table.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import hydra
from omegaconf import DictConfig, OmegaConf

from gdrl.agent import build_agent
from gdrl.checkpoint import load_checkpoint, load_loss_state
from gdrl.cli import one_line_composition_errors, user_errors
from gdrl.envs.config import GuideDogConfig
from gdrl.envs.factory import env_kind, guide_dog_env, make_episode_set_env, scenario_label
from gdrl.envs.rewards import RewardConfig
from gdrl.evaluation import (
    TimedPolicy,
    by_difficulty,
    eval_payload,
    plot_results,
    run_episodes,
    summarize,
)
from gdrl.loading import run_config
from gdrl.shield import shield_label, shield_suffix, trained_shield
from gdrl.train import resolve_device, shield_build

__all__ = [
    "EvalOptions",
    "agent_variant",
    "evaluate_checkpoint",
    "evaluate_env",
    "evaluate_policy",
    "format_table",
    "main",
    "shield_actor",
    "with_current_schema",
]

log = logging.getLogger(__name__)


@dataclass
class EvalOptions:
    """How an evaluation runs and what it writes: the ``eval.*`` keys of ``conf/evaluate.yaml``."""

    episodes: int = 64  # [episodes] pool episodes 0..N-1 of the held-out set
    scenario_seed: int = 100000  # the held-out maps
    max_steps: int | None = None  # [steps] per episode; None: the env's max_steps
    seed: int = 0  # the env's generator (sensor noise)
    device: str = "cpu"
    plot_episodes: int = 4  # trajectories drawn in trajectories.png
    animate: tuple[int, ...] = ()  # evaluation episodes written as episode_<i>.<format>
    animation_format: str = "gif"  # gif | mp4 (mp4 needs ffmpeg)
    fps: int = 8  # [frames/s] of the animations

    def validate(self) -> None:
        if self.episodes < 1:
            raise ValueError(f"eval.episodes must be >= 1, got {self.episodes}")
        bad = [i for i in self.animate if not 0 <= int(i) < self.episodes]
        if bad:
            raise ValueError(
                f"eval.animate: episodes {bad} are not among the {self.episodes} evaluated"
            )
        if self.animation_format not in ("gif", "mp4"):
            raise ValueError(
                f"eval.animation_format must be gif or mp4, got {self.animation_format!r}"
            )


def evaluate_checkpoint(
    checkpoint: str | Path,
    out_dir: str | Path,
    *,
    env_overrides: list[str] = (),
    variant: str | None = None,
    trust: bool = False,
    shield=None,
    **options,
) -> dict[str, Any]:
    """Greedy evaluation of ``checkpoint`` on held-out episodes; returns the summary.

    ``env_overrides`` are dot-list strings such as ``"env.scenario=corridor"``; ``variant``
    names the agent in reports (default: :func:`agent_variant`, with the shield's name);
    ``trust`` loads a checkpoint that pickles objects (:func:`gdrl.checkpoint.load_checkpoint`);
    ``shield`` (``(policy, env) -> policy``, e.g. :meth:`gdrl.shield.Shield.for_policy`) filters
    the agent's actions; ``options`` are :class:`EvalOptions` keys (``episodes``, ...).
    """
    opts = EvalOptions(**options)
    opts.validate()
    payload = load_checkpoint(checkpoint, key="checkpoint", trust=trust)
    cfg = run_config(payload, env_overrides, checkpoint)
    env = _held_out_env(cfg, opts)
    # the agent as the run built it; its loss module holds the trained Q-network's parameters
    agent = build_agent(cfg, env, env.device)
    load_loss_state(
        agent.loss, payload, what=f"checkpoint={checkpoint} does not fit env {list(env_overrides)}"
    )
    policy, shielded = shield_actor(shield, agent.actor, env, payload["config"], checkpoint)
    facts = {
        "checkpoint": str(checkpoint),
        "env_overrides": list(env_overrides),
        "scenario_seed": opts.scenario_seed,
        "reward": str(cfg.reward.get("name", "")),
        "variant": variant or agent_variant(payload["config"]) + shielded,
    }
    title = f"{Path(checkpoint).parent.name}{shielded}: greedy, {opts.episodes} episodes"
    return evaluate_env(env, policy, cfg, Path(out_dir), opts, facts, title)


def shield_actor(shield, actor, env, config, checkpoint) -> tuple[Any, str]:
    """The checkpoint's ``actor`` under ``shield`` (``(policy, env) -> policy`` or ``None``) in
    ``env``, and what its name gains (:func:`gdrl.shield.shield_suffix`, beside the shield the
    run ``config`` trained under); a warning where it trained under one and runs without it."""
    trained = trained_shield(config)
    if shield is None:
        if trained:
            log.warning(
                "checkpoint=%s trained under shield=%s and is evaluated without it (shield=%s "
                "evaluates it as it trained)",
                checkpoint,
                trained,
                trained,
            )
        return actor, shield_suffix(None, trained)
    if guide_dog_env(env) is None:
        raise ValueError("a shield needs gdrl's guide-dog env (its model and maps)")
    policy = shield(actor, guide_dog_env(env))
    knows = getattr(policy, "knows", type(policy).__name__)
    return policy, shield_suffix(knows, trained)


def evaluate_policy(cfg: DictConfig, out_dir: str | Path, **options) -> dict[str, Any]:
    """A baseline, ``cfg.policy`` (``conf/policy/*.yaml``: its ``name`` and a ``build`` factory
    called with the env), on the held-out episodes of ``cfg.env`` and ``cfg.reward``;
    ``options`` are :class:`EvalOptions` keys."""
    opts = EvalOptions(**options)
    opts.validate()
    env = _held_out_env(cfg, opts)
    policy = hydra.utils.instantiate(cfg.policy.build)(guide_dog_env(env))
    name = str(cfg.policy.name)
    facts = {"policy": name, "scenario_seed": opts.scenario_seed, "reward": str(cfg.reward.name)}
    title = f"{name}: {opts.episodes} episodes, scenario={cfg.env.scenario}"
    return evaluate_env(env, policy, cfg, Path(out_dir), opts, facts, title)


def agent_variant(config: dict) -> str:
    """How a report names the agent a run config trained: its algorithm's network, reward and
    training scenario, e.g. ``D3QN paper (random-trained)``, and the shield it trained under
    (``D3QN paper (random-trained, pair shield)``); the run's own ``variant`` if it set one
    (``variant=NAME`` at training, as ``experiment=corridor`` does)."""
    if config.get("variant"):
        return str(config["variant"])
    env, reward = config.get("env", {}), config.get("reward", {})
    trained = scenario_label(env) if "scenario" in env else "?"
    shield = shield_label(config)
    under = f", {shield}" if shield else ""
    return f"D3QN {reward.get('name', '?')} ({trained}-trained{under})"


def _held_out_env(cfg: DictConfig, opts: EvalOptions):
    return make_episode_set_env(
        cfg,
        episodes=opts.episodes,
        scenario_seed=opts.scenario_seed,
        seed=opts.seed,
        device=resolve_device(opts.device),
    )


def evaluate_env(
    env, policy, cfg, out_dir: Path, opts: EvalOptions, facts: dict, title: str
) -> dict[str, Any]:
    """Runs ``policy`` on every world of ``env`` once (world ``i`` on pool episode ``i``) and
    writes eval.json, the picture and the animations into ``out_dir``; returns the summary
    (with ``facts`` and the decision time). ``cfg.env.max_steps`` is the time limit unless
    ``opts.max_steps`` sets one."""
    out_dir.mkdir(parents=True, exist_ok=True)
    steps = opts.max_steps if opts.max_steps is not None else cfg.env.get("max_steps", 300)
    timed = TimedPolicy(policy)
    results = run_episodes(env, timed, max_steps=int(steps))
    summary = summarize(results)
    summary.update(decision_ms_per_step=timed.ms_per_step, **facts)
    base = guide_dog_env(env)
    if base is not None:
        summary["scenario"] = scenario_label(base.config)
        summary["by_difficulty"] = by_difficulty(results)
        if base.feasibility is not None:  # the share of drawn episodes the lattice rejected
            summary["feasibility_rejected_share"] = base.feasibility.rejected_share
        if base.routes is not None:  # env.route: episodes that kept the grid's targets
            summary["routes_kept"] = base.routes.kept
    if hasattr(policy, "stats"):  # a planner's own counts (plans found, planning time)
        summary.update(policy.stats())
    payload = eval_payload(summary, results, trajectories=opts.plot_episodes)
    (out_dir / "eval.json").write_text(json.dumps(payload, indent=2))
    plot_results(env, results, out_dir / "trajectories.png", count=opts.plot_episodes, title=title)
    for i in opts.animate:
        path = out_dir / f"episode_{int(i)}.{opts.animation_format}"
        _animate(env, results[int(i)], path, opts.fps)
    return summary


def with_current_schema(cfg: DictConfig) -> DictConfig:
    """A guide-dog run config from any gdrl version on the current env and reward schemas, so
    every key exists and can be overridden. A setting an older run did not have takes the
    meaning it had then: turns on fixed-radius arcs, no jackknife term and no episode end on it,
    every pedestrian observed, walls or not."""
    if env_kind(cfg) != "guide_dog":
        return cfg
    env = OmegaConf.to_container(cfg.env, resolve=True)
    reward = OmegaConf.to_container(cfg.reward, resolve=True)
    env.setdefault("actions", {}).setdefault("turn_model", "arc")
    env.setdefault("pedestrian_visibility", "all")
    if "terminate_on_jackknife" not in reward:
        reward["terminate_on_jackknife"] = False
        reward.setdefault("weights", {}).setdefault("jackknife", 0.0)
    cfg.env = OmegaConf.merge(OmegaConf.structured(GuideDogConfig), env)
    cfg.reward = OmegaConf.merge(OmegaConf.structured(RewardConfig), reward)
    return cfg


def _animate(env, result, path: Path, fps: int) -> None:
    from gdrl.plotting import animate_trajectory

    base = guide_dog_env(env)
    if base is None:
        raise ValueError("eval.animate needs gdrl's own env (maps and paths to draw)")
    animate_trajectory(base.pool, result.record(), path, fps=fps)


def format_table(summary: dict[str, Any]) -> str:
    rows = [(k, v) for k, v in summary.items() if isinstance(v, int | float) or v is None]
    width = max(len(k) for k, _ in rows)
    lines = [f"{'metric':<{width}}  value", "-" * (width + 12)]
    for key, value in rows:
        text = "-" if value is None else f"{value:.4g}" if isinstance(value, float) else str(value)
        lines.append(f"{key:<{width}}  {text}")
    for level, row in summary.get("by_difficulty", {}).items():
        lines.append(
            f"{level}: {row['episodes']} episodes, safe success {row['safe_success_rate']:.3f}"
        )
    return "\n".join(lines)


one_line_composition_errors()  # an override Hydra cannot compose: one line, exit 2


@hydra.main(version_base="1.3", config_path="../conf", config_name="evaluate")
def main(cfg: DictConfig) -> float:
    with user_errors():
        return _main(cfg)


def _main(cfg: DictConfig) -> float:
    hydra_cfg = hydra.core.hydra_config.HydraConfig.get()
    out_dir = Path(hydra_cfg.runtime.output_dir)
    if (cfg.checkpoint is None) == (cfg.get("policy") is None):
        raise ValueError(
            "evaluate: give checkpoint=PATH (a trained agent) or policy=NAME (a baseline)"
        )
    common = {
        "episodes": int(cfg.eval.episodes),
        "scenario_seed": int(cfg.eval.scenario_seed),
        "max_steps": int(cfg.eval.max_steps),
        "seed": int(cfg.seed),
        "device": str(cfg.device),
        "plot_episodes": int(cfg.eval.plot_episodes),
        "animate": tuple(int(i) for i in cfg.eval.animate),
        "animation_format": str(cfg.eval.animation_format),
        "fps": int(cfg.eval.fps),
    }
    shield = shield_build(cfg)
    if shield is not None and cfg.checkpoint is None:
        raise ValueError("shield=NAME filters a trained agent's actions: give checkpoint=PATH")
    if cfg.checkpoint is None:
        summary = evaluate_policy(cfg, out_dir, **common)
    else:
        task = hydra_cfg.overrides.task
        groups = [o for o in task if o.split("=", 1)[0].startswith(("env/", "reward"))]
        if groups:
            raise ValueError(
                f"{groups}: group and reward overrides do not apply to a checkpoint's env and "
                "reward; use env.KEY=VALUE"
            )
        env_overrides = [o.lstrip("+") for o in task if o.lstrip("+").startswith("env.")]
        summary = evaluate_checkpoint(
            cfg.checkpoint,
            out_dir,
            env_overrides=env_overrides,
            variant=cfg.get("variant"),
            trust=bool(cfg.trust_checkpoint),
            shield=shield,
            **common,
        )
    print(format_table(summary))  # the CLI's output; the library functions only log
    log.info("wrote %s", out_dir / "eval.json")
    return float(summary["success_rate"])


if __name__ == "__main__":
    main()
