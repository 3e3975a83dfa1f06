"""The Hydra side of gdrl's settings: the structured schemas of the ``env`` and ``reward`` groups,
and the checks of a training config before anything is built (every message names the key).

The env and reward dataclasses (:class:`~gdrl.envs.config.GuideDogConfig`,
:class:`~gdrl.envs.rewards.RewardConfig`) are stored in Hydra's ConfigStore as
``env/guide_dog_schema`` and ``reward/reward_schema``; ``conf/env/guide_dog.yaml`` and
``conf/reward/*.yaml`` start from them, so each default is written once (in the dataclass), a
misspelt or mistyped key is an error at composition, and the YAML states only what differs.
Importing :mod:`gdrl` registers them.
"""

from __future__ import annotations

import math

from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from gdrl.envs.config import GuideDogConfig
from gdrl.envs.observations import OBSERVATION_TYPES, VectorObservation
from gdrl.envs.rewards import RewardConfig
from gdrl.evaluation import SUMMARY_METRICS

__all__ = ["ConfigError", "register_configs", "validate_train_config"]


def register_configs() -> None:
    """Stores the env and reward schemas in Hydra's ConfigStore (idempotent)."""
    store = ConfigStore.instance()
    store.store(group="env", name="guide_dog_schema", node=GuideDogConfig)
    store.store(group="reward", name="reward_schema", node=RewardConfig)


register_configs()


class ConfigError(ValueError):
    """A config value that cannot work; the message names the key."""


def _number(node: DictConfig, key: str, *, minimum: float, strict: bool = True, integer=False):
    """``node[last part of key]``, checked to be a number above ``minimum``; ``key`` is for messages."""
    value = node[key.rsplit(".", 1)[-1]]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{key} must be a number, got {value!r}")
    try:
        finite = math.isfinite(value)
    except OverflowError:  # an integer beyond any float
        finite = False
    if not finite:
        raise ConfigError(f"{key} must be finite, got {str(value)[:40]}")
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
    if not isinstance(worlds, int) or worlds < 1:
        raise ConfigError(f"env.batch_size must be [B] with B >= 1, got {list(cfg.env.batch_size)}")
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
    if algo.get("lr_schedule", "constant") not in ("constant", "cosine"):
        raise ConfigError(f"algo.lr_schedule must be constant or cosine, got {algo.lr_schedule!r}")
    if "lr_final" in algo and not 0 <= _number(algo, "algo.lr_final", minimum=0, strict=False) <= 1:
        raise ConfigError(f"algo.lr_final must be in [0, 1], got {algo.lr_final}")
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
    # a vector network reads any kind that extends the vector (vector_clearance, ...)
    extends = have in OBSERVATION_TYPES and issubclass(OBSERVATION_TYPES[have], VectorObservation)
    if wanted is not None and wanted != have and not (wanted == "vector" and extends):
        raise ConfigError(
            f"model={cfg.model.name} reads env.observation={wanted}, but env.observation={have}"
        )
    _validate_schedules(cfg)
    _validate_demonstrations(cfg)
    _validate_punishment(cfg)
    metric = cfg.get("optimized_metric", "success_rate")
    if metric not in SUMMARY_METRICS:
        raise ConfigError(
            f"optimized_metric={metric!r} is not an evaluation metric; choose one of "
            f"{list(SUMMARY_METRICS)}"
        )
    if str(cfg.device) not in ("cpu", "cuda", "auto") and not str(cfg.device).startswith("cuda:"):
        raise ConfigError(f"device must be cpu, cuda or auto, got {cfg.device!r}")


def _validate_schedules(cfg: DictConfig) -> None:
    """The exploration, evaluation and checkpoint schedules and the seed."""
    exploration = cfg.algo.exploration
    if "annealing_frames" in exploration:
        _number(
            exploration, "algo.exploration.annealing_frames", minimum=0, strict=False, integer=True
        )
    _number(cfg.eval, "eval.episodes", minimum=0, integer=True)
    for key in ("every_frames", "max_steps", "plot_episodes"):
        if cfg.eval.get(key) is not None:
            _number(cfg.eval, f"eval.{key}", minimum=0, strict=key == "max_steps", integer=True)
    select = cfg.eval.get("select", "last")
    if select not in ("last", "best"):
        raise ConfigError(f"eval.select must be last or best, got {select!r}")
    if select == "best":
        _number(cfg.eval, "eval.select_every_frames", minimum=0, integer=True)
        _number(cfg.eval, "eval.validation_seed", minimum=0, strict=False, integer=True)
        if cfg.eval.get("validation_episodes") is not None:
            _number(cfg.eval, "eval.validation_episodes", minimum=0, integer=True)
        if cfg.eval.validation_seed == cfg.eval.scenario_seed:
            raise ConfigError(
                "eval.validation_seed must differ from eval.scenario_seed: the held-out maps "
                "would take part in choosing the snapshot they then measure"
            )
    if cfg.get("checkpoint") and cfg.checkpoint.get("every_frames") is not None:
        _number(cfg.checkpoint, "checkpoint.every_frames", minimum=0, strict=False, integer=True)
    _number(cfg, "seed", minimum=0, strict=False, integer=True)
    if cfg.get("time_limit_min") is not None:
        _number(cfg, "time_limit_min", minimum=0)


def _validate_demonstrations(cfg: DictConfig) -> None:
    demos = cfg.algo.get("demonstrations")
    if not demos:
        return
    frames = _number(demos, "algo.demonstrations.frames", minimum=0, strict=False, integer=True)
    if not frames:
        return
    for key in ("worlds", "batch_size"):
        _number(demos, f"algo.demonstrations.{key}", minimum=0, integer=True)
    for key in ("margin", "weight", "pretrain_updates"):
        _number(demos, f"algo.demonstrations.{key}", minimum=0, strict=False)
    if cfg.algo.prioritized:
        raise ConfigError(
            "algo.demonstrations: not with algo.prioritized=true (uniform replay only)"
        )
    if cfg.env.get("kind", "guide_dog") != "guide_dog" or cfg.env.get("observation") == "frames":
        raise ConfigError(
            "algo.demonstrations: the expert drives the guide-dog world with vector observations "
            f"only, got env.kind={cfg.env.get('kind', 'guide_dog')}, "
            f"env.observation={cfg.env.get('observation')}"
        )


def _validate_punishment(cfg: DictConfig) -> None:
    """``shield.punish``: a finite reward, under a shield, with a buffer of loose transitions."""
    shield = cfg.get("shield") or {}
    punish = shield.get("punish")
    if punish is None:
        return
    if (
        isinstance(punish, bool)
        or not isinstance(punish, (int, float))
        or not math.isfinite(punish)
    ):
        raise ConfigError(f"shield.punish must be a finite reward or null, got {punish!r}")
    if not shield.get("build"):
        raise ConfigError("shield.punish needs a shield to rule actions out: shield=pair|map|crowd")
    if cfg.env.get("observation", "vector") == "frames":
        raise ConfigError(
            "shield.punish stores single transitions, which a frames buffer (each world's time "
            "axis) cannot hold: vector observations only"
        )
