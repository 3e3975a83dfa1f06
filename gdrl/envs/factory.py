"""Building the environment from keyword arguments or from the Hydra config (``cfg.env``, ``cfg.reward``)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from torchrl.envs import EnvBase, TransformedEnv

from gdrl.envs.guide_dog import GuideDogEnv
from gdrl.envs.resets import RowCatFrames, RowMergedTransformedEnv

__all__ = [
    "STACKED_OBSERVATION",
    "STACKED_PIXELS",
    "env_kind",
    "env_kwargs_from_config",
    "frame_stacker",
    "guide_dog_env",
    "history_stacker",
    "make_env",
    "make_episode_set_env",
    "scenario_label",
    "stack_frames",
]


def _to_container(node: Any) -> Any:
    try:
        from omegaconf import DictConfig, ListConfig, OmegaConf
    except ImportError:  # pragma: no cover - hydra-core is a dependency
        return node
    if isinstance(node, DictConfig | ListConfig):
        return OmegaConf.to_container(node, resolve=True)
    return node


def _reward_kwargs(reward: Mapping[str, Any] | None) -> dict[str, Any] | None:
    """The reward node with ``custom_terms`` instantiated (``_target_`` + ``_partial_``, or a dotted path)."""
    if reward is None:
        return None
    reward = dict(reward)
    custom = reward.pop("custom_terms", None) or {}
    terms = {}
    for name, spec in custom.items():
        from hydra.utils import get_method, instantiate

        if isinstance(spec, str):
            terms[name] = get_method(spec)
        elif isinstance(spec, Mapping) and "_target_" in spec:
            terms[name] = instantiate(spec)
        else:
            terms[name] = spec
    reward["custom_terms"] = terms
    return reward


def env_kwargs_from_config(
    env_cfg: Mapping[str, Any], reward_cfg: Mapping[str, Any] | None = None
) -> dict:
    """``GuideDogEnv`` keyword arguments from the env (and reward) config nodes."""
    kwargs = dict(_to_container(env_cfg))
    kwargs.pop("_target_", None)
    reward = _reward_kwargs(_to_container(reward_cfg))
    if reward is not None:
        kwargs["reward"] = reward
    return kwargs


STACKED_PIXELS = "pixels_stack"
STACKED_OBSERVATION = "observation_stack"
GUIDE_DOG_ONLY = ("pool_size", "lidar")  # set by conf/debug/tiny.yaml for any env


def frame_stacker(frame_stack: int) -> RowCatFrames:
    """TorchRL's ``CatFrames`` (as :class:`~gdrl.envs.resets.RowCatFrames`, the same stacks
    built by rows) from single ``"pixels"`` to ``"pixels_stack"`` (channel dim).

    The single frame stays in the data, so a replay buffer can store single frames and stack
    them again at sampling (``CatFrames.make_rb_transform_and_sampler``).
    """
    return RowCatFrames(N=frame_stack, dim=-3, in_keys=["pixels"], out_keys=[STACKED_PIXELS])


def history_stacker(history: int) -> RowCatFrames:
    """TorchRL's ``CatFrames`` (as :class:`~gdrl.envs.resets.RowCatFrames`) of the last
    ``history`` ``"observation"`` vectors, oldest first, to ``"observation_stack"``; an episode
    starts with its first vector repeated."""
    return RowCatFrames(N=history, dim=-1, in_keys=["observation"], out_keys=[STACKED_OBSERVATION])


def stack_frames(env: GuideDogEnv) -> EnvBase:
    """Wraps a ``frames`` env in :func:`frame_stacker` (``env.frame_stack`` frames), a vector env
    with ``env.observation_history`` > 1 in :func:`history_stacker`."""
    if env.observation_kind == "frames":
        return RowMergedTransformedEnv(env, frame_stacker(env.frame_stack))
    if env.config.observation_history > 1:
        return RowMergedTransformedEnv(env, history_stacker(env.config.observation_history))
    return env


def env_kind(cfg: Mapping[str, Any]) -> str:
    """Which simulator a run config (or its ``env`` node) builds: ``guide_dog`` or ``highway``."""
    return str(cfg.get("env", cfg).get("kind", "guide_dog"))


def guide_dog_env(env: EnvBase) -> GuideDogEnv | None:
    """The ``GuideDogEnv`` inside ``env`` (under its transforms), or ``None`` for another simulator."""
    base = env.base_env if isinstance(env, TransformedEnv) else env
    return base if isinstance(base, GuideDogEnv) else None


def make_env(cfg: Mapping[str, Any] | None = None, **overrides: Any) -> EnvBase:
    """The environment of a Hydra config, with frame stacking for ``observation=frames``.

    ``cfg`` is either the whole run config (with ``env`` and optionally ``reward`` nodes) or an env
    node; ``overrides`` replace env keys. ``make_env(batch_size=[4])`` builds the defaults.
    """
    cfg = _to_container(cfg) if cfg is not None else {}
    env_cfg = cfg.get("env", cfg)
    if env_kind(cfg) == "highway":  # another simulator for the same agent
        from gdrl.envs.highway import make_highway_env

        # debug=tiny's speed-ups of the guide-dog world (a small pool, an eager LiDAR) have no
        # meaning there; any other unknown key is a TypeError
        kwargs = {k: v for k, v in {**env_cfg, **overrides}.items() if k not in GUIDE_DOG_ONLY}
        return make_highway_env(**kwargs)
    if "env" in cfg:
        kwargs = env_kwargs_from_config(cfg["env"], cfg.get("reward"))
    else:
        kwargs = env_kwargs_from_config(cfg)
    kwargs.update(overrides)
    return stack_frames(GuideDogEnv(**kwargs))


def make_episode_set_env(cfg, *, episodes: int, scenario_seed: int, seed: int, device) -> EnvBase:
    """One world per episode of a fixed set: pool episodes ``0..episodes-1`` of the maps of
    ``scenario_seed`` (a held-out or a validation set), the env generator at ``seed``. Another
    env kind (highway) gets the batch alone."""
    extra = {}
    if env_kind(cfg) == "guide_dog":
        extra = {"pool_size": episodes, "scenario_seed": scenario_seed}
    return make_env(cfg, batch_size=[episodes], seed=seed, device=device, **extra)


def scenario_label(env) -> str:
    """``random``, ``corridor`` or ``map:<file stem>`` for an env config (mapping or dataclass)."""
    get = env.get if isinstance(env, dict) else lambda k, d=None: getattr(env, k, d)
    scenario = str(get("scenario", "?"))
    if scenario == "map" and get("map_file"):
        return f"map:{Path(str(get('map_file'))).stem}"
    return scenario
