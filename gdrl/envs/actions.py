"""Discrete action sets: each action changes the target-speed level and picks a turn direction.

``meta`` follows highway-env's ``DiscreteMetaAction`` (same order and names):

====  ========  ====================================================================
 id   name      effect on the commands for the coming step
====  ========  ====================================================================
 0    LEFT      keep the target speed; turn left:  ``omega = +v / turn_radius``
 1    IDLE      keep the target speed; drive straight: ``omega = 0``
 2    RIGHT     keep the target speed; turn right: ``omega = -v / turn_radius``
 3    FASTER    next higher level of ``target_speeds`` (saturates); ``omega = 0``
 4    SLOWER    next lower level of ``target_speeds`` (saturates); ``omega = 0``
====  ========  ====================================================================

The speed ``v`` moves towards the target speed at most ``robot.max_accel`` [m/s^2]; turns are
given as a curvature, so the path radius is ``turn_radius`` at every speed and the follower's
steady circle exists whenever ``turn_radius`` clears the jackknife limit
``sqrt(cane_length^2 - hitch_offset^2)`` (checked at construction).

``lattice`` is every combination of a speed-level change in ``(-1, 0, +1)`` with a turn in
``(left, straight, right)``: 9 actions, ``id = 3 * (change + 1) + turn`` with turn 0 left,
1 straight, 2 right. The network's output size is :attr:`ActionSet.n`.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from gdrl.sim.robot import RobotConfig

__all__ = ["ACTION_SETS", "ActionConfig", "ActionSet", "make_action_set"]


@dataclass
class ActionConfig:
    kind: str = "meta"  # meta | lattice
    target_speeds: tuple[float, ...] = (0.12, 0.24, 0.36)  # [m/s] levels FASTER/SLOWER move between
    turn_radius: float = 2.0  # [m] path radius of LEFT/RIGHT
    initial_speed_level: int = 0  # index into target_speeds at reset

    def validate(self, prefix: str = "env.actions", *, robot: RobotConfig) -> None:
        if self.kind not in ACTION_SETS:
            raise ValueError(
                f"{prefix}.kind: unknown action set {self.kind!r}; choose one of {sorted(ACTION_SETS)}"
            )
        speeds = list(self.target_speeds)
        if (
            not speeds
            or any(not 0 < s <= robot.max_speed for s in speeds)
            or speeds != sorted(speeds)
        ):
            raise ValueError(
                f"{prefix}.target_speeds must be increasing, in (0, robot.max_speed="
                f"{robot.max_speed}] m/s; got {speeds}"
            )
        if not 0 <= self.initial_speed_level < len(speeds):
            raise ValueError(
                f"{prefix}.initial_speed_level must index target_speeds, got "
                f"{self.initial_speed_level}"
            )
        limit = robot.turn_radius_limit
        if self.turn_radius < limit:
            raise ValueError(
                f"{prefix}.turn_radius={self.turn_radius} m is below the jackknife limit "
                f"sqrt(cane_length^2 - hitch_offset^2) = {limit:.3f} m: the follower would have no "
                "steady circle"
            )


@dataclass(frozen=True)
class ActionSet:
    """A table of actions: ``speed_change[a]`` in levels and ``turn[a]`` in ``{+1, 0, -1}``."""

    names: tuple[str, ...]
    speed_change: Tensor  # (n,) long
    turn: Tensor  # (n,) float, +1 left (counter-clockwise), -1 right

    @property
    def n(self) -> int:
        return len(self.names)

    def to(self, device) -> ActionSet:
        return ActionSet(self.names, self.speed_change.to(device), self.turn.to(device))


def _meta() -> ActionSet:
    return ActionSet(
        ("LEFT", "IDLE", "RIGHT", "FASTER", "SLOWER"),
        torch.tensor([0, 0, 0, 1, -1]),
        torch.tensor([1.0, 0.0, -1.0, 0.0, 0.0]),
    )


def _lattice() -> ActionSet:
    changes = torch.tensor([-1, 0, 1]).repeat_interleave(3)
    turns = torch.tensor([1.0, 0.0, -1.0]).repeat(3)
    speed = {-1: "SLOWER", 0: "KEEP", 1: "FASTER"}
    turn = {1.0: "LEFT", 0.0: "STRAIGHT", -1.0: "RIGHT"}
    names = tuple(f"{speed[int(c)]}_{turn[float(t)]}" for c, t in zip(changes, turns, strict=True))
    return ActionSet(names, changes, turns)


ACTION_SETS = {"meta": _meta, "lattice": _lattice}


def make_action_set(kind: str) -> ActionSet:
    if kind not in ACTION_SETS:
        raise ValueError(
            f"env.actions.kind: unknown action set {kind!r}; choose one of {sorted(ACTION_SETS)}"
        )
    return ACTION_SETS[kind]()
