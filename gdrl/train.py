"""Training the D3QN agent: ``python -m gdrl.train [overrides]`` (or ``gdrl-train``).

:func:`train` is a plain function that reads like a table of contents: build the envs and the
agent (:func:`gdrl.agent.build_agent`), resume, :func:`fit` (collect with TorchRL's
``Collector``, store, :meth:`~gdrl.agent.Agent.update`, log, evaluate, checkpoint), evaluate on
the held-out set, write the artefacts (:func:`gdrl.training.write_artifacts`). :func:`main` is
the thin Hydra shell around it that returns ``cfg.optimized_metric`` to sweepers.
"""

from __future__ import annotations

import json
import logging
import signal
import sys
import time
from pathlib import Path
from typing import Any

import hydra
import torch
from omegaconf import DictConfig, OmegaConf
from torchrl.collectors import Collector
from torchrl.data.postprocs import MultiStep
from torchrl.envs import RewardSum, Timer, TransformedEnv
from tqdm import tqdm

from gdrl.agent import Agent, build_agent
from gdrl.checkpoint import load_checkpoint, save_checkpoint
from gdrl.cli import one_line_composition_errors, user_errors
from gdrl.config import validate_train_config
from gdrl.envs.factory import env_kind, make_env, make_episode_set_env
from gdrl.envs.resets import RowMergedTransformedEnv
from gdrl.evaluation import run_episodes, summarize
from gdrl.shield import ShieldedExploration, punishments, shield_label, shield_punish, shielded
from gdrl.training import (
    PhaseTimer,
    TrainState,
    batch_metrics,
    summary_table,
    timed,
    trim_scalar_logs,
    write_artifacts,
)
from gdrl.training.demonstrations import add_demonstrations, pretrain
from gdrl.training.metrics import env_seconds
from gdrl.training.selection import make_selection

__all__ = ["TrainingInterrupted", "build_envs", "fit", "main", "resolve_device", "train"]

log = logging.getLogger(__name__)

# where the time goes: the simulator, the policy with the collector's bookkeeping, replay
# (extend and sample), the learner (loss, backward, optimiser, target) and the rest (metrics,
# logging, evaluation, checkpoints)
PHASES = ("env", "policy", "replay", "learner", "other")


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
        env = RowMergedTransformedEnv(env)  # TorchRL's, with partial resets merged by rows
    # TorchRL's Timer, innermost, times the simulator's own steps and resets (see env_seconds)
    env.insert_transform(0, Timer())
    env.append_transform(RewardSum())
    held_out = make_episode_set_env(
        cfg,
        episodes=int(cfg.eval.episodes),
        scenario_seed=int(cfg.eval.scenario_seed),
        seed=int(cfg.seed) + 1,
        device=device,
    )
    return env, held_out


class TrainingInterrupted(Exception):
    """SIGINT or SIGTERM stopped the run; its last checkpoint is ``checkpoint``."""

    def __init__(self, signum: int, frames: int, checkpoint: Path) -> None:
        self.signum, self.frames, self.checkpoint = signum, frames, checkpoint
        name = signal.Signals(signum).name
        super().__init__(
            f"{name} at {frames} frames: checkpoint {checkpoint} written; "
            f"continue with resume={checkpoint}"
        )


class _StopRequests:
    """SIGINT and SIGTERM, while training, ask the loop to stop after its batch (a second one
    stops at once); the previous handlers come back on exit. Main thread only, as Python's
    signal handlers are."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.signum: int | None = None
        self._previous = {}

    def __enter__(self) -> _StopRequests:
        import threading

        if threading.current_thread() is threading.main_thread():
            self._previous = {s: signal.signal(s, self._request) for s in self.SIGNALS}
        return self

    def _request(self, signum, frame) -> None:
        if self.signum is not None:  # asked twice: stop now
            raise KeyboardInterrupt
        self.signum = signum
        log.warning("%s: stopping after this batch", signal.Signals(signum).name)

    def __exit__(self, *exc) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)


def evaluate(actor, eval_env, cfg: DictConfig):
    """The greedy ``actor`` on the held-out worlds of ``eval_env``, under the run's shield."""
    policy = shielded(shield_build(cfg), actor, eval_env)
    results = run_episodes(eval_env, policy, max_steps=int(cfg.eval.max_steps))
    return results, summarize(results)


def shield_build(cfg: DictConfig):
    """The ``(policy, env) -> policy`` factory of the run's shield (``shield=pair|map|crowd``), or
    ``None``: the run explores, validates and evaluates under it."""
    shield = cfg.get("shield") or {}
    return hydra.utils.instantiate(shield["build"]) if shield.get("build") else None


def train(cfg: DictConfig, run_dir: str | Path) -> dict[str, Any]:
    """Trains, evaluates and writes the checkpoint, ``eval.json`` and plots into ``run_dir``."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    for stale in run_dir.glob("*.tmp"):  # a write that a kill interrupted; the last file stands
        stale.unlink()
    validate_train_config(cfg)
    trust = bool(cfg.get("trust_checkpoint", False))
    resume = load_checkpoint(cfg.resume, trust=trust) if cfg.resume else None
    torch.manual_seed(int(cfg.seed))
    device = resolve_device(str(cfg.device))
    env, eval_env = build_envs(cfg, device)
    agent = build_agent(cfg, env, device)
    shielded(shield_build(cfg), agent.actor, env)  # an env the shield cannot model: refused now
    selection = make_selection(cfg, agent.actor, device, shield=shield_build(cfg))
    state = TrainState(agent, selection=selection)
    if resume is not None:
        finished = _resume(cfg, state, resume, env, run_dir)
        if finished is not None:
            return finished
    logger = _make_logger(cfg, run_dir)
    timer = PhaseTimer(PHASES)
    demos = cfg.algo.get("demonstrations") or {}
    if demos.get("frames") and state.frames < int(cfg.algo.total_frames):
        with timer("other"):
            add_demonstrations(cfg, state.agent, device)
        if state.updates == 0:
            with timer("learner"):
                state.updates += pretrain(state.agent, int(demos.get("pretrain_updates", 0)))
    if state.frames < int(cfg.algo.total_frames):
        stopped = fit(cfg, env, eval_env, state, timer=timer, logger=logger, run_dir=run_dir)
        if stopped is not None:
            raise TrainingInterrupted(stopped, state.frames, _checkpoint(cfg, state, run_dir))

    if state.selection is not None:  # the last weights are a candidate too
        with timer("other"):
            state.selection.consider(state.frames)
            state.selection.restore()
    results, summary = evaluate(state.agent.actor, eval_env, cfg)
    _checkpoint(cfg, state, run_dir)
    summary.update(_run_facts(cfg, state, timer))
    if state.selection is not None:
        summary.update(state.selection.facts())
    write_artifacts(
        run_dir,
        summary=summary,
        results=results,
        curves=state.curves,
        eval_env=eval_env,
        plot_episodes=int(cfg.eval.plot_episodes),
        title=f"greedy agent on held-out episodes, reward={cfg.reward.get('name', '')}",
    )
    if logger is not None:
        for key, value in summary.items():
            if isinstance(value, int | float):
                logger.log_scalar(f"eval/{key}", value, step=state.frames)
    log.info("evaluation: %s", {k: v for k, v in summary.items() if k != "time_share"})
    return summary


def fit(cfg: DictConfig, env, eval_env, state: TrainState, *, timer, logger, run_dir):
    """Collects and learns until ``algo.total_frames`` (or ``time_limit_min`` minutes of this
    loop, if sooner); evaluates and checkpoints on the way. Returns ``None``, or the signal
    (SIGINT, SIGTERM) that stopped it after a batch."""
    algo, agent = cfg.algo, state.agent
    total = int(algo.total_frames)
    next_eval = state.frames + int(cfg.eval.every_frames or total + 1)
    next_ckpt = state.frames + int(cfg.checkpoint.every_frames or total + 1)
    select_every = int(cfg.eval.get("select_every_frames") or total + 1)
    next_select = state.frames + select_every
    collector = _make_collector(cfg, env, state)
    punish = shield_punish(cfg)
    interactive = cfg.progress_bar and sys.stderr.isatty()
    bar = tqdm(total=total, initial=state.frames, unit="frames", disable=not interactive)
    started = time.perf_counter()
    limit = cfg.get("time_limit_min")
    deadline = started + 60.0 * float(limit) if limit is not None else float("inf")
    with _StopRequests() as stop:
        for data in timed(collector, timer, "policy"):
            timer.move(env_seconds(data), "policy", "env")
            with timer("replay"):
                state.frames += data.numel()
                agent.buffer.extend(agent.to_store(data))
                if punish is not None:  # the actions the shield ruled out, ended as punished
                    _extend(agent, punishments(data, punish))
            losses = (
                _learn(agent, algo, state, timer) if state.frames >= algo.init_random_frames else []
            )
            with timer("other"):
                agent.egreedy.step(data.numel())
                collector.update_policy_weights_()
                metrics = _record(state, data, losses, started)
                if state.frames >= next_eval:
                    _, summary = evaluate(agent.actor, eval_env, cfg)
                    metrics.update({f"eval/{k}": v for k, v in summary.items()})
                    next_eval += int(cfg.eval.every_frames)
                if state.selection is not None and state.frames >= next_select:
                    metrics["eval/validation"] = state.selection.consider(state.frames)
                    next_select += select_every
                _log(logger, metrics, state.frames)
                bar.update(data.numel())
                bar.set_postfix(_postfix(metrics))
                if state.frames >= next_ckpt:
                    _checkpoint(cfg, state, run_dir)
                    next_ckpt += int(cfg.checkpoint.every_frames)
            if stop.signum is not None:
                break
            if time.perf_counter() >= deadline:
                log.info("time_limit_min=%s: stopping at %d frames", limit, state.frames)
                break
    collector.shutdown()
    bar.close()
    return stop.signum


def _extend(agent: Agent, transitions) -> None:
    """Stores ``transitions`` ``(K,)`` in the replay buffer, if there are any."""
    if transitions.batch_size[0]:  # (TensorDict.numel() of an empty batch is 1)
        agent.buffer.extend(agent.to_store(transitions))


def _learn(agent: Agent, algo, state: TrainState, timer: PhaseTimer) -> list[torch.Tensor]:
    """``algo.num_updates`` gradient steps on batches sampled from the replay buffer (and from
    the demonstrations, when the run has them)."""
    losses = []
    for _ in range(int(algo.num_updates)):
        with timer("replay"):
            batch = agent.buffer.sample().to(agent.device)
            demo = agent.demos.sample().to(agent.device) if agent.demos is not None else None
        with timer("learner"):
            losses.append(agent.update(batch, demo))
    state.updates += len(losses)
    return losses


def _record(state: TrainState, data, losses, started: float) -> dict[str, float | None]:
    """The batch's metrics, with the learning curves of ``state`` extended by them."""
    metrics = batch_metrics(data)
    metrics["train/epsilon"] = float(state.agent.egreedy.eps)
    metrics["train/frames_per_s"] = state.frames / max(time.perf_counter() - started, 1e-9)
    if metrics["train/episode_reward"] is not None:
        state.curves.add_episodes(
            state.frames, metrics["train/episode_reward"], metrics["train/success"]
        )
    if losses:
        metrics["train/loss"] = float(torch.stack(losses).mean())
        state.curves.add_loss(state.updates, metrics["train/loss"])
    return metrics


def _make_collector(cfg: DictConfig, env, state: TrainState) -> Collector:
    algo, agent, build = cfg.algo, state.agent, shield_build(cfg)
    policy, random_frames = agent.policy, max(int(algo.init_random_frames) - state.frames, 0)
    if build is not None:  # the shield's actions, explored; random ones among them at first
        policy = ShieldedExploration(shielded(build, agent.actor, env), agent.egreedy)
    collector = Collector(
        env,
        policy,
        frames_per_batch=int(algo.frames_per_batch),
        total_frames=int(algo.total_frames) - state.frames,
        init_random_frames=random_frames if build is None else 0,
        device=agent.device,
        storing_device=agent.device,
        auto_register_policy_transforms=True,
        # n-step targets: TorchRL's MultiStep rewrites reward and next state; the TD(0)
        # estimator discounts by gamma ** steps_to_next_obs
        postproc=MultiStep(gamma=algo.gamma, n_steps=int(algo.n_steps))
        if algo.n_steps > 1
        else None,
    )
    if build is not None:  # the collector called it once to find its keys: not a frame
        policy.restart(random_frames)
    return collector


def _make_logger(cfg: DictConfig, run_dir: Path):
    if cfg.get("logger") and "_target_" in cfg.logger:
        return hydra.utils.instantiate(cfg.logger, log_dir=str(run_dir))
    return None


def _log(logger, metrics: dict[str, float | None], step: int) -> None:
    if logger is None:
        return
    for key, value in metrics.items():
        if value is not None:
            logger.log_scalar(key, value, step=step)


def _postfix(metrics: dict[str, float | None]) -> dict[str, str]:
    def fmt(key, spec=".2f"):
        value = metrics.get(key)
        return "-" if value is None else format(value, spec)

    return {
        "reward": fmt("train/episode_reward"),
        "success": fmt("train/success"),
        "fps": fmt("train/frames_per_s", ".0f"),
    }


def _checkpoint(cfg: DictConfig, state: TrainState, run_dir: Path) -> Path:
    payload = state.state_dict(buffer=bool(cfg.checkpoint.save_buffer))
    payload["config"] = OmegaConf.to_container(cfg, resolve=True)
    return save_checkpoint(run_dir / "checkpoint.pt", payload)


def _finished(cfg: DictConfig, resume: dict):
    """A resumed run that has all its frames: the summary of its ``eval.json`` if it has one
    (nothing is trained or written again), else ``None`` (it is evaluated again)."""
    frames = resume["state"]["frames"]
    done = Path(cfg.resume).with_name("eval.json")
    log.info(
        "resume: %s has %d of algo.total_frames=%d frames: nothing to train",
        cfg.resume,
        frames,
        int(cfg.algo.total_frames),
    )
    if not done.is_file():
        return None
    print(f"{cfg.resume}: the run is finished ({frames} frames); its evaluation is {done}")
    return json.loads(done.read_text())["summary"]


def _resume(cfg: DictConfig, state: TrainState, resume: dict, env, run_dir: Path):
    """Loads the checkpoint ``resume`` into ``state``; returns the summary of a run that had
    already finished, else ``None``."""
    state.load_state_dict(resume, what=_mismatch(cfg, env))
    log.info("resumed from %s at %d frames, %d updates", cfg.resume, state.frames, state.updates)
    if state.frames >= int(cfg.algo.total_frames):  # a finished run: nothing to do
        finished = _finished(cfg, resume)
        if finished is not None:
            return finished
    if shield_label(resume["config"]) != shield_label(cfg):  # its buffer is the old run's
        log.warning(
            "resume: %s trained under %s, this run trains under %s",
            cfg.resume,
            shield_label(resume["config"]) or "no shield",
            shield_label(cfg) or "no shield",
        )
    if trim_scalar_logs(run_dir, state.frames):  # logged after the checkpoint, before a kill
        log.info("resume: dropped the log rows past %d frames", state.frames)
    return None


def _mismatch(cfg: DictConfig, env) -> str:
    return (
        f"resume: {cfg.resume} does not match model={cfg.model.name} with "
        f"{env.action_spec.space.n} actions"
    )


def _run_facts(cfg: DictConfig, state: TrainState, timer: PhaseTimer) -> dict[str, Any]:
    """What the summary says of the run itself: its size, its time and what it trained."""
    guide_dog = env_kind(cfg) == "guide_dog"
    limited = cfg.get("time_limit_min") is not None
    punish = shield_punish(cfg)
    return {
        **({"time_limit_reached": state.frames < int(cfg.algo.total_frames)} if limited else {}),
        "frames": state.frames,
        "updates": state.updates,
        "train_seconds": timer.total,
        "time_s": dict(timer.seconds),
        "time_share": timer.shares(),
        "reward": str(cfg.reward.get("name", "")) if guide_dog else "env",
        "scenario": str(cfg.env.get("scenario", cfg.env.get("id", ""))),
        **({"trained_shield": str(cfg.shield.name)} if shield_build(cfg) is not None else {}),
        **({"shield_punish": punish} if punish is not None else {}),
        **report_variant(cfg),
    }


def report_variant(cfg: DictConfig) -> dict[str, str]:
    """``{"variant": NAME}`` where ``gdrl.report`` should not name the run by its reward alone:
    the run's ``variant=NAME``, or its reward and the shield it trained under."""
    if cfg.get("variant"):
        return {"variant": str(cfg.variant)}
    shield = shield_label(cfg)
    return {"variant": f"{cfg.reward.get('name', '')} + {shield}"} if shield else {}


one_line_composition_errors()  # an override Hydra cannot compose: one line, exit 2


@hydra.main(version_base="1.3", config_path="../conf", config_name="train")
def main(cfg: DictConfig) -> float:
    began = time.perf_counter()
    run_dir = Path(hydra.core.hydra_config.HydraConfig.get().runtime.output_dir)
    try:
        with user_errors():
            summary = train(cfg, run_dir)
    except TrainingInterrupted as stopped:
        print(f"interrupted: {stopped}", file=sys.stderr)
        raise SystemExit(128 + stopped.signum) from None
    except Exception:
        log.exception("training failed; run directory %s", run_dir)
        raise
    print(summary_table(summary, time.perf_counter() - began))  # the CLI's output
    value = summary[cfg.optimized_metric]
    return float("nan") if value is None else float(value)  # None: e.g. no success to time


if __name__ == "__main__":
    main()
