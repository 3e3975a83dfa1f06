"""The speed and turn-rate commands of an action, in numpy: :meth:`GuideDogEnv.commands`
(:mod:`gdrl.envs.guide_dog`) for one robot that keeps its speed level between decisions."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Command", "Commander"]


@dataclass(frozen=True)
class Command:
    """What one action commands for the coming ``dt``."""

    speed_level: int  # index into target_speeds_m_s
    speed: float  # [m/s] towards the level's speed, within max_accel * dt of the measured one
    turn_rate: float  # [rad/s] counter-clockwise positive (a ROS Twist's angular.z)


class Commander:
    """The action set of a sidecar ``card`` (its ``actions`` entry), with the speed level as
    state: FASTER and SLOWER move it, the others keep it."""

    def __init__(self, card: dict[str, Any]) -> None:
        acts = card["actions"]
        self.names = list(acts["names"])
        self.speed_change = np.asarray(acts["speed_change"], dtype=np.int64)
        self.turn = np.asarray(acts["turn"], dtype=np.float64)
        self.speeds = np.asarray(acts["target_speeds_m_s"], dtype=np.float64)
        self.turn_model = acts["turn_model"]
        self.turn_rate = float(acts["turn_rate_rad_s"])
        self.turn_radius = float(acts["turn_radius_m"])
        self.max_change = float(acts["max_accel_m_s2"]) * float(acts["dt_s"])
        self.max_turn_change = float(acts["max_angular_accel_rad_s2"]) * float(acts["dt_s"])
        self.initial_level = int(acts["initial_speed_level"])
        self.turn_at_rest = bool(acts.get("turn_at_rest", True))  # older sidecars: True
        self.level = self.initial_level

    def reset(self) -> None:
        """A new episode: back to the initial speed level."""
        self.level = self.initial_level

    def command(self, action: int, speed: float, turn_rate: float) -> Command:
        """The command of ``action`` given the measured ``speed`` [m/s] and ``turn_rate``
        [rad/s]; moves the speed level."""
        action = int(action)
        if not 0 <= action < len(self.names):
            raise ValueError(f"action: {action} is not one of the {len(self.names)} actions")
        self.level = int(np.clip(self.level + self.speed_change[action], 0, len(self.speeds) - 1))
        step = np.clip(self.speeds[self.level] - speed, -self.max_change, self.max_change)
        new_speed = float(speed + step)
        turn = self.turn[action]
        if not self.turn_at_rest and self.speeds[self.level] <= 0:
            turn = 0.0  # a pair at rest holds still (ActionConfig.turn_at_rest)
        wanted = (
            turn * new_speed / self.turn_radius
            if self.turn_model == "arc"
            else turn * self.turn_rate
        )
        omega = float(
            np.clip(wanted, turn_rate - self.max_turn_change, turn_rate + self.max_turn_change)
        )
        return Command(self.level, new_speed, omega)
