"""An exported policy's sidecar (``policy.onnx.json``) read as data: its size, its keys and the
type and range of every value the runtime uses are checked before anything is built from it.

A sidecar may come with someone else's policy, so a malformed one is one :class:`SidecarError`
naming the file and the key, not a ``KeyError`` deep in the runtime.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

__all__ = ["MAX_SIDECAR_BYTES", "SidecarError", "check_card", "read_card"]

MAX_SIDECAR_BYTES = 1 << 20


class SidecarError(ValueError):
    """A policy sidecar that is malformed; the message names the file and the key."""


def read_card(card: Path) -> dict[str, Any]:
    """The checked sidecar in ``card``."""
    if card.stat().st_size > MAX_SIDECAR_BYTES:
        raise SidecarError(f"policy sidecar {card}: larger than {MAX_SIDECAR_BYTES} bytes")
    try:
        data = json.loads(card.read_text())
    except ValueError as err:  # not UTF-8, not JSON, or an integer too long to convert
        raise SidecarError(f"policy sidecar {card}: not JSON ({err})") from err
    check_card(data, card)
    return data


def check_card(card: Any, path: Path | str) -> None:
    """Raises :class:`SidecarError` unless ``card`` has what the runtime reads, well typed."""

    def fail(key: str, what: str):
        raise SidecarError(f"policy sidecar {path}: '{key}' {what}")

    if not isinstance(card, dict):
        raise SidecarError(f"policy sidecar {path}: not a JSON object")
    if card.get("format") not in ("onnx", "pt2"):
        fail("format", "must be onnx or pt2")
    io = _node(card, "input", fail)
    if not isinstance(io.get("name"), str) or io.get("dtype") not in ("float32", "uint8"):
        fail("input", "needs a 'name' and a 'dtype' of float32 or uint8")
    shape = io.get("shape")
    if not isinstance(shape, list) or len(shape) < 2 or not all(_count(n) for n in shape[1:]):
        fail("input.shape", "must be [batch, positive sizes...]")
    _check_actions(_node(card, "actions", fail), fail)
    observation = _node(card, "observation", fail)
    if observation.get("kind") != "frames":
        _check_vector(card, observation, shape, fail)


def _node(card: dict, key: str, fail) -> dict:
    if not isinstance(card.get(key), dict):
        fail(key, "is missing or not an object")
    return card[key]


def _count(value, most: int = 1 << 20) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and 0 < value <= most


def _number(value, low: float = -math.inf, finite: bool = True) -> bool:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        value = float(value)
    except OverflowError:  # an integer beyond any float
        return False
    return not math.isnan(value) and value >= low and (math.isfinite(value) or not finite)


def _numbers(value, length: int | None = None, low: float = -math.inf) -> bool:
    return (
        isinstance(value, list)
        and (length is None or len(value) == length)
        and all(_number(v, low) for v in value)
    )


def _check_actions(acts: dict, fail) -> None:
    names = acts.get("names")
    if not isinstance(names, list) or not 0 < len(names) <= 64:
        fail("actions.names", "must be a list of 1 to 64 names")
    n = len(names)
    if not all(isinstance(x, str) for x in names):
        fail("actions.names", "must be strings")
    change = acts.get("speed_change")
    if not isinstance(change, list) or len(change) != n or not all(c in (-1, 0, 1) for c in change):
        fail("actions.speed_change", f"must be {n} of -1, 0, 1")
    if not _numbers(acts.get("turn"), n):
        fail("actions.turn", f"must be {n} finite numbers")
    speeds = acts.get("target_speeds_m_s")
    if not _numbers(speeds, low=0) or not speeds:
        fail("actions.target_speeds_m_s", "must be speeds >= 0 [m/s]")
    if acts.get("turn_model") not in ("arc", "rate"):
        fail("actions.turn_model", "must be arc or rate")
    for key in ("turn_rate_rad_s", "turn_radius_m"):
        if not _number(acts.get(key), 0):
            fail(f"actions.{key}", "must be a finite number >= 0")
    for key in ("max_accel_m_s2", "max_angular_accel_rad_s2", "dt_s"):
        if not _number(acts.get(key), 0, finite=key == "dt_s") or acts[key] == 0:
            fail(f"actions.{key}", "must be a number > 0")
    level = acts.get("initial_speed_level")
    if not isinstance(level, int) or isinstance(level, bool) or not 0 <= level < len(speeds):
        fail("actions.initial_speed_level", f"must be a level of the {len(speeds)} speeds")


def _check_vector(card: dict, observation: dict, shape: list, fail) -> None:
    lidar, pair = _node(card, "lidar", fail), _node(card, "pair", fail)
    beams = lidar.get("beams")
    if not _count(beams, 1 << 14):
        fail("lidar.beams", "must be a count of 1 to 16384")
    if not _numbers(lidar.get("angles_rad"), beams):
        fail("lidar.angles_rad", f"must be {beams} finite angles")
    for key in ("max_range_m", "observation_range_m"):
        if not _number(lidar.get(key), 0) or lidar[key] == 0:
            fail(f"lidar.{key}", "must be a finite range > 0 [m]")
    if not _number(pair.get("cane_length_m"), 0) or not _number(pair.get("hitch_offset_m"), 0):
        fail("pair", "needs 'cane_length_m' and 'hitch_offset_m', finite and >= 0 [m]")
    if not _number(pair.get("follower_radius_m", 0.0), 0):
        fail("pair.follower_radius_m", "must be a finite radius >= 0 [m]")
    layout = observation.get("layout")
    if not isinstance(layout, list) or not layout:
        fail("observation.layout", "must list the vector's parts")
    for part in layout:
        scale = part.get("scale") if isinstance(part, dict) else None
        scale = scale if isinstance(scale, list) and scale else [scale]
        good = isinstance(part, dict) and isinstance(part.get("name"), str)
        if not (good and _count(part.get("size")) and _numbers(scale) and all(scale)):
            fail("observation.layout", f"part {part!r} needs a name, a size and scales != 0")
    names = [p["name"] for p in layout]
    missing = [n for n in ("lidar_ranges", "follower_xy", "speed", "turn_rate") if n not in names]
    if missing:
        fail("observation.layout", f"lacks the parts {missing} the runtime builds")
    for part in layout:
        scale = part["scale"]
        if part["name"].startswith("pedestrian_") and not (
            isinstance(scale, list) and len(scale) == 2
        ):
            fail("observation.layout", f"part {part['name']} needs two scales [m, m/s]")
        if not part["name"].startswith("pedestrian_") and isinstance(scale, list):
            fail("observation.layout", f"part {part['name']} needs one scale")
    history = _check_sight_and_history(observation, fail)
    if sum(p["size"] for p in layout) * history != shape[-1]:
        fail(
            "observation.layout",
            f"sizes add up to {sum(p['size'] for p in layout)} (times a history of {history}), "
            f"not the input's {shape[-1]}",
        )


def _check_sight_and_history(observation: dict, fail) -> int:
    """Checks the optional ``history`` (a count, 1 if absent) and ``pedestrian_visibility``;
    returns the history."""
    history = observation.get("history", 1)
    if not _count(history, 1 << 10):
        fail("observation.history", "must be a count of 1 to 1024 observations")
    sight = observation.get("pedestrian_visibility", {"rule": "all"})
    if not isinstance(sight, dict) or sight.get("rule") not in ("scan", "all"):
        fail("observation.pedestrian_visibility", "needs a rule, scan or all")
    if sight["rule"] == "scan" and not all(
        _number(sight.get(key), 0) for key in ("radius_m", "tolerance_m")
    ):
        fail("observation.pedestrian_visibility", "needs radius_m and tolerance_m >= 0 [m]")
    return history
