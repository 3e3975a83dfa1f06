"""Trained agents from checkpoints: :func:`load_policy` is the public way to use one from Python.

A checkpoint holds its run's config; :func:`load_trained` rebuilds from it a one-world env (for
the specs, the beams and the action set) and the Q-network, and loads the trained weights.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from omegaconf import DictConfig, OmegaConf
from torchrl.envs import EnvBase
from torchrl.modules import QValueActor

from gdrl.checkpoint import CheckpointError, load_checkpoint, load_loss_state

__all__ = ["TrainedAgent", "load_policy", "load_trained", "run_config"]


@dataclass
class TrainedAgent:
    """A checkpoint's greedy actor with the config and a one-world env of its run."""

    actor: QValueActor  # reads the env's observation keys, writes action and action_value
    config: DictConfig  # the run's config, on the current schema
    env: EnvBase  # one world of the run's env (specs, beams, action set)
    checkpoint: Path


def run_config(payload: dict, env_overrides: Sequence[str] = (), checkpoint="checkpoint"):
    """The checkpoint's run config on today's schema
    (:func:`gdrl.evaluate.with_current_schema`), with ``env_overrides`` (``"env.KEY=VALUE"``)
    applied; a key the schema lacks is an error."""
    from gdrl.evaluate import with_current_schema

    try:
        cfg = with_current_schema(OmegaConf.create(payload["config"]))
    except Exception as err:  # omegaconf's validation errors run over several lines
        reason = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise CheckpointError(f"{checkpoint}: its config does not fit gdrl's ({reason})") from err
    OmegaConf.set_struct(cfg, True)
    try:
        return OmegaConf.merge(cfg, OmegaConf.from_dotlist(list(env_overrides)))
    except Exception as err:  # omegaconf raises its own key errors; name the override
        raise ValueError(
            f"cannot apply {list(env_overrides)} to {checkpoint}'s config: {err}"
        ) from err


def load_trained(
    checkpoint: str | Path,
    device="cpu",
    *,
    env_overrides: Sequence[str] = (),
    trust: bool = False,
) -> TrainedAgent:
    """The trained agent of ``checkpoint`` on ``device``, eager (no ``torch.compile``);
    ``trust`` loads a checkpoint that pickles objects (:func:`gdrl.checkpoint.load_checkpoint`)."""
    from gdrl.agent import build_agent
    from gdrl.envs.factory import env_kind, make_env

    payload = load_checkpoint(checkpoint, key="checkpoint", trust=trust)
    cfg = run_config(payload, env_overrides, checkpoint)
    cfg.compile = False
    one = {"batch_size": [1]}
    if env_kind(cfg) == "guide_dog":
        one["pool_size"] = 1
        if cfg.env.get("scenario") == "mixed":  # the agent's specs: one random map will do
            one["scenario"] = "random"
    env = make_env(cfg, device=device, **one)
    agent = build_agent(cfg, env, device)
    load_loss_state(agent.loss, payload, what=f"checkpoint={checkpoint} does not fit its env")
    agent.actor.eval()
    return TrainedAgent(agent.actor, cfg, env, Path(checkpoint))


def load_policy(checkpoint: str | Path, device="cpu", *, trust: bool = False) -> QValueActor:
    """The greedy actor of ``checkpoint``, a TorchRL ``TensorDictModule``: it reads the
    observation key its env gives (``observation``, or ``pixels_stack`` for frames, then
    ``pair_state`` with ``env.frame_pair_state``) and writes ``action`` and ``action_value``.
    Raises :class:`gdrl.checkpoint.CheckpointError` for a missing, unreadable or malformed file,
    and for one that pickles objects unless ``trust``."""
    return load_trained(checkpoint, device, trust=trust).actor
