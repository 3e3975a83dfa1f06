"""Checks of a training config before anything is built: every message names the key."""

from __future__ import annotations

from omegaconf import DictConfig

__all__ = ["ConfigError", "validate_train_config"]


class ConfigError(ValueError):
    """A config value that cannot work; the message names the key."""


def _number(node: DictConfig, key: str, *, minimum: float, strict: bool = True, integer=False):
    """``node[last part of key]``, checked to be a number above ``minimum``; ``key`` is for messages."""
    value = node[key.rsplit(".", 1)[-1]]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{key} must be a number, got {value!r}")
    if integer and int(value) != value:
        raise ConfigError(f"{key} must be an integer, got {value!r}")
    if (value <= minimum) if strict else (value < minimum):
        raise ConfigError(f"{key} must be {'>' if strict else '>='} {minimum}, got {value!r}")
    return value


def validate_train_config(cfg: DictConfig) -> None:
    algo = cfg.algo
    for key in ("lr", "gamma", "max_grad_norm"):
        _number(algo, f"algo.{key}", minimum=0)
    if algo.gamma > 1:
        raise ConfigError(f"algo.gamma must be <= 1, got {algo.gamma}")
    for key in ("total_frames", "frames_per_batch", "buffer_size", "batch_size", "num_updates"):
        _number(algo, f"algo.{key}", minimum=0, integer=True)
    _number(algo, "algo.init_random_frames", minimum=0, strict=False, integer=True)
    _number(algo, "algo.n_steps", minimum=1, strict=False, integer=True)
    if algo.batch_size > algo.buffer_size:
        raise ConfigError(
            f"algo.batch_size={algo.batch_size} is larger than algo.buffer_size={algo.buffer_size}"
        )
    worlds = cfg.env.batch_size[0] if "batch_size" in cfg.env else 1
    if "frames_per_batch" in algo and algo.frames_per_batch % worlds:
        raise ConfigError(
            f"algo.frames_per_batch={algo.frames_per_batch} is not a multiple of "
            f"env.batch_size={worlds}"
        )
    exploration = algo.exploration
    for key in ("eps_init", "eps_end"):
        value = _number(exploration, f"algo.exploration.{key}", minimum=0, strict=False)
        if value > 1:
            raise ConfigError(f"algo.exploration.{key} must be in [0, 1], got {value}")
    if algo.loss_function not in ("smooth_l1", "l2", "l1"):
        raise ConfigError(
            f"algo.loss_function must be smooth_l1, l2 or l1, got {algo.loss_function!r}"
        )
    if algo.target_update.kind not in ("soft", "hard"):
        raise ConfigError(
            f"algo.target_update.kind must be soft or hard, got {algo.target_update.kind!r}"
        )
    if algo.target_update.kind == "soft":
        tau = _number(algo.target_update, "algo.target_update.tau", minimum=0)
        if tau > 1:
            raise ConfigError(f"algo.target_update.tau must be in (0, 1], got {tau}")
    else:
        _number(algo.target_update, "algo.target_update.interval", minimum=0, integer=True)
    wanted = cfg.model.get("observation")
    have = cfg.env.get("observation", "vector")
    if wanted is not None and wanted != have:
        raise ConfigError(
            f"model={cfg.model.name} reads env.observation={wanted}, but env.observation={have}"
        )
    _number(cfg.eval, "eval.episodes", minimum=0, integer=True)
    if str(cfg.device) not in ("cpu", "cuda", "auto") and not str(cfg.device).startswith("cuda:"):
        raise ConfigError(f"device must be cpu, cuda or auto, got {cfg.device!r}")
