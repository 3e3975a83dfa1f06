"""Training the D3QN agent: ``python -m gdrl.train [overrides]`` (or ``gdrl-train``).

``train(cfg, run_dir)`` is a plain function; :func:`main` is the thin Hydra shell around it that
returns the final evaluation success rate (for sweepers). The loop reads top to bottom: collect
with TorchRL's ``Collector``, store, update with ``DQNLoss``, move the target, log, evaluate,
checkpoint.
"""

from __future__ import annotations

import json
import logging
import sys
import time
from pathlib import Path
from typing import Any

import hydra
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf
from torchrl.collectors import Collector
from torchrl.data.postprocs import MultiStep
from torchrl.envs import RewardSum, Timer, TransformedEnv
from tqdm import tqdm

from gdrl.agent import (
    loss_keys,
    make_exploration,
    make_loss,
    make_qvalue_actor,
    make_replay_buffer,
    make_target_updater,
    observation_key,
)
from gdrl.checkpoint import load_checkpoint, load_loss_state, save_checkpoint
from gdrl.compiling import compile_or_eager
from gdrl.config import validate_train_config
from gdrl.envs.factory import make_env
from gdrl.evaluation import eval_payload, plot_results, run_episodes, summarize
from gdrl.plotting import plot_curve

__all__ = ["main", "train"]

log = logging.getLogger(__name__)

_BUFFER_PARTS = ("storage", "sampler", "writer")


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise ValueError("device=cuda, but CUDA is not available on this machine")
    return torch.device(name)


def build_envs(cfg: DictConfig, device: torch.device):
    """The training env (with episode-return bookkeeping) and the held-out evaluation env."""
    env = make_env(cfg, device=device)
    if not isinstance(env, TransformedEnv):
        env = TransformedEnv(env)
    # TorchRL's Timer, innermost, times the simulator's own steps and resets (see _env_seconds)
    env.insert_transform(0, Timer())
    env.append_transform(RewardSum())
    episodes = int(cfg.eval.episodes)
    held_out = {"batch_size": [episodes], "seed": int(cfg.seed) + 1, "device": device}
    if cfg.env.get("kind", "guide_dog") == "guide_dog":
        held_out.update(
            pool_size=episodes,  # the held-out set is pool episodes 0..episodes-1
            scenario_seed=int(cfg.eval.scenario_seed),
        )
    return env, make_env(cfg, **held_out)


def evaluate(actor, eval_env, cfg: DictConfig):
    results = run_episodes(eval_env, actor, max_steps=int(cfg.eval.max_steps))
    return results, summarize(results)


def _env_seconds(data) -> float:
    """Seconds the simulator spent on a collected batch ``(B, T)``, from TorchRL's ``Timer``
    (each world of a step carries the same time; resets are timed at the root)."""
    first = data[0] if data.batch_dims > 1 else data
    return float(first["next", "time_step"].sum() + first["time_reset"].sum())


def _mean(values: torch.Tensor) -> float | None:
    return float(values.float().mean()) if values.numel() else None


def train(cfg: DictConfig, run_dir: str | Path) -> dict[str, Any]:
    """Trains, evaluates and writes the checkpoint, ``eval.json`` and plots into ``run_dir``."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    validate_train_config(cfg)
    resume = load_checkpoint(cfg.resume) if cfg.resume else None
    torch.manual_seed(int(cfg.seed))
    device = resolve_device(str(cfg.device))
    algo = cfg.algo

    env, eval_env = build_envs(cfg, device)
    in_key = observation_key(env)
    network = instantiate(cfg.model.network, num_actions=env.action_spec.space.n)
    actor = make_qvalue_actor(network, env, in_key, device)
    policy, egreedy = make_exploration(actor, env, algo.exploration, device)
    loss = make_loss(
        actor, gamma=algo.gamma, loss_function=algo.loss_function, double_dqn=algo.double_dqn
    )
    target_updater = make_target_updater(loss, algo.target_update)
    # fused Adam: the same update in one kernel per step (1.1x faster updates here)
    optimizer = torch.optim.Adam(
        loss.parameters(), lr=algo.lr, fused=device.type in ("cpu", "cuda") or None
    )
    buffer, to_store = make_replay_buffer(
        env,
        size=int(algo.buffer_size),
        batch_size=int(algo.batch_size),
        prioritized=bool(algo.prioritized),
        alpha=algo.priority_alpha,
        beta=algo.priority_beta,
        keys=loss_keys(loss),  # only what the loss reads: the env's ground truth stays out
    )
    # a failed compilation warns and falls back to the eager loss (the same maths)
    update = compile_or_eager(loss, what="compile=true") if cfg.compile else loss

    state = {
        "frames": 0,
        "updates": 0,
        "history": {"frames": [], "episode_reward": [], "success": [], "updates": [], "loss": []},
    }
    if resume is not None:
        load_loss_state(
            loss,
            resume,
            what=f"resume: {cfg.resume} does not match model={cfg.model.name} with "
            f"{env.action_spec.space.n} actions",
        )
        optimizer.load_state_dict(resume["optimizer"])
        egreedy.load_state_dict(resume["egreedy"])
        if resume.get("buffer") is not None:
            for part, part_state in resume["buffer"].items():
                getattr(buffer, part).load_state_dict(part_state)
        state = resume["state"]
        log.info(
            "resumed from %s at %d frames, %d updates",
            cfg.resume,
            state["frames"],
            state["updates"],
        )

    def checkpoint(path: Path) -> Path:
        payload = {
            "loss": loss.state_dict(),  # the Q-network and its target
            "optimizer": optimizer.state_dict(),
            "egreedy": egreedy.state_dict(),
            "state": state,
            "config": OmegaConf.to_container(cfg, resolve=True),
            # storage, sampler and writer: the buffer's transform (CatFrames) holds no data
            "buffer": {part: getattr(buffer, part).state_dict() for part in _BUFFER_PARTS}
            if cfg.checkpoint.save_buffer
            else None,
        }
        return save_checkpoint(path, payload)

    total = int(algo.total_frames)
    remaining = total - state["frames"]
    logger = None
    if cfg.get("logger") and "_target_" in cfg.logger:
        logger = instantiate(cfg.logger, log_dir=str(run_dir))
    interactive = cfg.progress_bar and sys.stderr.isatty()
    bar = tqdm(total=total, initial=state["frames"], unit="frames", disable=not interactive)
    # where the time goes: the simulator, the policy with the collector's bookkeeping, replay
    # (extend and sample), the learner (loss, backward, optimiser, target) and the rest (metrics,
    # logging, evaluation, checkpoints)
    timers = dict.fromkeys(("env", "policy", "replay", "learner", "other"), 0.0)
    next_eval = state["frames"] + int(cfg.eval.every_frames or total + 1)
    next_ckpt = state["frames"] + int(cfg.checkpoint.every_frames or total + 1)
    summary = None

    if remaining > 0:
        collector = Collector(
            env,
            policy,
            frames_per_batch=int(algo.frames_per_batch),
            total_frames=remaining,
            init_random_frames=max(int(algo.init_random_frames) - state["frames"], 0),
            device=device,
            storing_device=device,
            auto_register_policy_transforms=True,
            # n-step targets: TorchRL's MultiStep rewrites reward and next state; the TD(0)
            # estimator discounts by gamma ** steps_to_next_obs
            postproc=MultiStep(gamma=algo.gamma, n_steps=int(algo.n_steps))
            if algo.n_steps > 1
            else None,
        )
        started = time.perf_counter()
        tick = started
        for data in collector:
            now = time.perf_counter()
            env_seconds = _env_seconds(data)
            timers["env"] += env_seconds
            timers["policy"] += now - tick - env_seconds
            frames_now = data.numel()
            state["frames"] += frames_now
            buffer.extend(to_store(data))
            timers["replay"] += time.perf_counter() - now

            losses = []
            if state["frames"] >= algo.init_random_frames:
                for _ in range(int(algo.num_updates)):
                    tick = time.perf_counter()
                    batch = buffer.sample().to(device)
                    sampled = time.perf_counter()
                    timers["replay"] += sampled - tick
                    loss_td = update(batch)
                    optimizer.zero_grad(set_to_none=True)
                    loss_td["loss"].backward()
                    torch.nn.utils.clip_grad_norm_(loss.parameters(), algo.max_grad_norm)
                    optimizer.step()
                    target_updater.step()
                    if algo.prioritized:
                        buffer.update_tensordict_priority(batch)
                    losses.append(loss_td["loss"].detach())
                    timers["learner"] += time.perf_counter() - sampled
                state["updates"] += len(losses)
            tick = time.perf_counter()
            egreedy.step(frames_now)
            collector.update_policy_weights_()

            nxt = data["next"]
            done = nxt["done"][..., 0]
            episode_reward = _mean(nxt["episode_reward"][..., 0][done])
            metrics = {
                "train/epsilon": float(egreedy.eps),
                "train/frames_per_s": state["frames"] / max(time.perf_counter() - started, 1e-9),
            }
            if ("collision", "robot") in nxt.keys(True):  # gdrl's ground truth
                metrics["train/robot_collision"] = _mean(nxt["collision", "robot"][..., 0][done])
                metrics["train/follower_collision_per_step"] = _mean(nxt["collision", "follower"])
                success = _mean(nxt["success"][..., 0][done])
            else:  # another env: an episode that was not terminated reached its time limit
                success = _mean(~nxt["terminated"][..., 0][done])
            if episode_reward is not None:
                metrics["train/episode_reward"] = episode_reward
                metrics["train/success"] = success
                state["history"]["frames"].append(state["frames"])
                state["history"]["episode_reward"].append(episode_reward)
                state["history"]["success"].append(success)
            for name, value in nxt.get("reward_terms", {}).items():
                metrics[f"train/reward_terms/{name}"] = float(value.mean())
            if losses:
                mean_loss = float(torch.stack(losses).mean())
                metrics["train/loss"] = mean_loss
                state["history"]["updates"].append(state["updates"])
                state["history"]["loss"].append(mean_loss)
            if state["frames"] >= next_eval:
                _, summary = evaluate(actor, eval_env, cfg)
                metrics.update({f"eval/{k}": v for k, v in summary.items()})
                next_eval += int(cfg.eval.every_frames)
            if logger is not None:
                for key, value in metrics.items():
                    if value is not None:
                        logger.log_scalar(key, value, step=state["frames"])
            bar.update(frames_now)
            bar.set_postfix(
                reward=f"{episode_reward:.2f}" if episode_reward is not None else "-",
                success=f"{success:.2f}" if success is not None else "-",
                fps=f"{metrics['train/frames_per_s']:.0f}",
            )
            if state["frames"] >= next_ckpt:
                checkpoint(run_dir / "checkpoint.pt")
                next_ckpt += int(cfg.checkpoint.every_frames)
            timers["other"] += time.perf_counter() - tick
            tick = time.perf_counter()
        collector.shutdown()
    bar.close()

    results, summary = evaluate(actor, eval_env, cfg)
    checkpoint(run_dir / "checkpoint.pt")
    elapsed = sum(timers.values())
    summary.update(
        frames=state["frames"],
        updates=state["updates"],
        train_seconds=elapsed,
        time_s=dict(timers),
        time_share={k: v / elapsed for k, v in timers.items()} if elapsed else {},
        reward=str(cfg.reward.get("name", ""))
        if cfg.env.get("kind", "guide_dog") == "guide_dog"
        else "env",
        scenario=str(cfg.env.get("scenario", cfg.env.get("id", ""))),
    )
    (run_dir / "eval.json").write_text(
        json.dumps(
            eval_payload(summary, results, trajectories=int(cfg.eval.plot_episodes)), indent=2
        )
    )
    hist = state["history"]
    if hist["frames"]:
        plot_curve(
            hist["frames"],
            hist["episode_reward"],
            run_dir / "episode_reward.png",
            xlabel="frames",
            ylabel="episode reward",
            title="Episode reward (cf. Fig. 7)",
        )
    if hist["updates"]:
        plot_curve(
            hist["updates"],
            hist["loss"],
            run_dir / "loss.png",
            xlabel="updates",
            ylabel="Huber loss",
            title="Loss (cf. Fig. 8)",
        )
    plot_results(
        eval_env,
        results,
        run_dir / "trajectories.png",
        count=int(cfg.eval.plot_episodes),
        title=f"greedy agent on held-out episodes, reward={cfg.reward.get('name', '')}",
    )
    if logger is not None:
        for key, value in summary.items():
            if isinstance(value, int | float):
                logger.log_scalar(f"eval/{key}", value, step=state["frames"])
    log.info("evaluation: %s", {k: v for k, v in summary.items() if k != "time_share"})
    return summary


@hydra.main(version_base="1.3", config_path="../conf", config_name="train")
def main(cfg: DictConfig) -> float:
    run_dir = Path(hydra.core.hydra_config.HydraConfig.get().runtime.output_dir)
    try:
        summary = train(cfg, run_dir)
    except Exception:
        log.exception("training failed; run directory %s", run_dir)
        raise
    return float(summary["success_rate"])


if __name__ == "__main__":
    main()
