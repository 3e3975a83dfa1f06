"""The sidecar of an exported policy: what a runtime needs to build its input and read its output."""

from __future__ import annotations

from typing import Any

from gdrl.agent import observation_key
from gdrl.envs.factory import guide_dog_env
from gdrl.envs.observations import SIGHT_TOLERANCE
from gdrl.loading import TrainedAgent

__all__ = ["action_card", "env_card", "policy_card", "vector_layout"]


def single_input(trained: TrainedAgent) -> str:
    """The one key ``trained``'s actor reads; an exported graph takes one input, so an agent
    that reads more (frames with ``env.frame_pair_state``) is refused."""
    key, keys = observation_key(trained.env), list(trained.actor.in_keys)
    if keys != [key]:
        why = " (env.frame_pair_state=true)" if "pair_state" in keys else ""
        raise ValueError(
            f"export: {trained.checkpoint} reads {keys}{why}; the exported graph takes one "
            f"input, {key!r}"
        )
    return key


def policy_card(trained: TrainedAgent, *, format: str = "onnx") -> dict[str, Any]:
    """A JSON-able description of ``trained``'s policy: the graph's input and outputs, and for a
    guide-dog agent the observation layout (:func:`vector_layout`), the LiDAR, the pair and the
    action set (:func:`action_card`)."""
    import gdrl

    key = single_input(trained)
    spec = trained.env.observation_spec[key]
    card: dict[str, Any] = {
        "gdrl_version": gdrl.__version__,
        "format": format,
        "checkpoint": str(trained.checkpoint),
        "input": {"name": key, "shape": ["batch", *spec.shape[1:]], "dtype": _dtype(spec.dtype)},
        "outputs": {
            "action": {"shape": ["batch"], "dtype": "int64"},
            "q_values": {"shape": ["batch", trained.env.action_spec.space.n], "dtype": "float32"},
        },
    }
    env = guide_dog_env(trained.env)
    if env is not None:
        card.update(env_card(env))
    return card


def env_card(env) -> dict[str, Any]:
    """The sidecar's part that a guide-dog env gives: ``observation`` (kind, frame stack,
    :func:`vector_layout`), ``lidar``, ``pair`` and ``actions`` (:func:`action_card`); all
    :class:`gdrl.deploy.ObservationBuilder` and :class:`gdrl.deploy.Commander` read."""
    cfg = env.config
    frames = cfg.observation == "frames"
    return {
        "observation": {
            "kind": cfg.observation,
            "frame_stack": cfg.frame_stack if frames else None,
            "layout": None if frames else vector_layout(env),
            "history": 1 if frames else cfg.observation_history,  # vectors side by side
            **(_sight(cfg) if cfg.observation == "vector_pedestrians" else {}),
        },
        "lidar": {
            "beams": cfg.lidar.beams,
            "angles_rad": [round(float(a), 7) for a in env.beams],
            "max_range_m": cfg.lidar.max_range,
            "observation_range_m": cfg.lidar.obs_range,
        },
        "pair": {
            "cane_length_m": env.robot.cane_length,
            "hitch_offset_m": env.robot.hitch,
            "follower_radius_m": env.robot.follower_radius,
        },
        "actions": action_card(env),
    }


def _sight(cfg) -> dict[str, Any]:
    """Whom ``vector_pedestrians`` observes (:meth:`VectorPedestriansObservation.visible`)."""
    return {
        "pedestrian_visibility": {
            "rule": cfg.pedestrian_visibility,
            "radius_m": cfg.pedestrians.radius[1],
            "tolerance_m": SIGHT_TOLERANCE,
        }
    }


def vector_layout(env) -> list[dict[str, Any]]:
    """The vector observation's parts in order: each its ``name``, ``size`` and the ``scale`` its
    reading is divided by (:mod:`gdrl.envs.observations` says what each is)."""
    cfg = env.config
    obs_range = cfg.lidar.obs_range
    layout = [
        {"name": "lidar_ranges", "size": cfg.lidar.beams, "scale": obs_range, "clip": [0, 1]},
        {"name": "follower_xy", "size": 2, "scale": env.robot.cane_length + env.robot.hitch},
        {"name": "speed", "size": 1, "scale": env.max_speed},
        {"name": "turn_rate", "size": 1, "scale": env.max_turn_rate},
    ]
    for k in range(cfg.observed_targets):
        layout.append({"name": f"target_{k}", "size": 3, "scale": obs_range, "clip": [0, 1]})
    if cfg.observation == "vector_clearance":  # the follower's gap (B, 1) and its direction (B, 2)
        layout.append(
            {"name": "follower_clearance", "size": 3, "scale": obs_range, "clip": [-1, 1]}
        )
    if cfg.observation == "vector_pedestrians":
        speed = cfg.pedestrians.speed[1]
        for k in range(cfg.observed_pedestrians):
            layout.append(
                {"name": f"pedestrian_{k}", "size": 4, "scale": [obs_range, speed], "clip": [-1, 1]}
            )
    return layout


def action_card(env) -> dict[str, Any]:
    """The action set and what each action commands: a speed-level change and a turn."""
    acts, cfg = env.action_set, env.action_config
    return {
        "kind": cfg.kind,
        "names": list(acts.names),
        "speed_change": [int(c) for c in acts.speed_change],
        "turn": [float(t) for t in acts.turn],
        "turn_model": cfg.turn_model,
        "turn_rate_rad_s": cfg.turn_rate,
        "turn_radius_m": cfg.turn_radius,
        "target_speeds_m_s": [float(s) for s in cfg.target_speeds],
        "initial_speed_level": cfg.initial_speed_level,
        "turn_at_rest": cfg.turn_at_rest,
        "max_accel_m_s2": env.robot.max_accel,
        "max_angular_accel_rad_s2": env.robot.angular_accel_limit,
        "dt_s": env.dt,
    }


def _dtype(dtype) -> str:
    return str(dtype).removeprefix("torch.")
