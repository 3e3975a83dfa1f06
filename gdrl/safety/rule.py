"""The safe-success rule, over per-episode flags.

An episode (an :class:`~gdrl.evaluation.EpisodeResult`, a row of ``eval.json`` or any mapping
with these keys) is a safe success when ``success`` holds and none of :data:`CONTACT_FLAGS` does.
A flag the episode does not hold (an ``eval.json`` written before it was measured) or holds as
``None`` (``pedestrian_collision`` in a world without pedestrians) counts as not touched.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import asdict, is_dataclass
from typing import Any

__all__ = ["CONTACT_FLAGS", "contact_flags", "is_safe_success", "safe_success_rate", "touched"]

# Each flag: whether, at any step of the episode, ...
CONTACT_FLAGS = (
    "robot_collision",  # the robot's footprint touched an obstacle
    "cane_collision",  # the cane touched an obstacle or a person
    "follower_collision",  # the follower's disc touched an obstacle (and the cane, if checked)
    "pedestrian_collision",  # the robot or the follower touched a person
    "jackknife",  # the hitch angle passed robot.max_hitch_angle: the cane pulled sideways
)


def _mapping(episode: Any) -> Mapping[str, Any]:
    if isinstance(episode, Mapping):
        return episode
    if is_dataclass(episode):
        return asdict(episode)
    raise TypeError(f"an episode is a mapping or a dataclass of flags, got {type(episode)}")


def contact_flags(episode: Any) -> dict[str, bool]:
    """Each of :data:`CONTACT_FLAGS` of ``episode``, as a bool (absent or ``None``: False)."""
    row = _mapping(episode)
    return {name: bool(row.get(name) or False) for name in CONTACT_FLAGS}


def touched(episode: Any) -> tuple[str, ...]:
    """The names of the flags ``episode`` raised, in :data:`CONTACT_FLAGS` order."""
    return tuple(name for name, raised in contact_flags(episode).items() if raised)


def is_safe_success(episode: Any) -> bool:
    """Whether ``episode`` reached the goal with no body touching anything and no jackknife."""
    return bool(_mapping(episode)["success"]) and not touched(episode)


def safe_success_rate(episodes: Iterable[Any]) -> float:
    """The share of ``episodes`` that are safe successes; ValueError for none."""
    flags = [is_safe_success(e) for e in episodes]
    if not flags:
        raise ValueError("no episodes to score")
    return sum(flags) / len(flags)
