"""Discrete action sets: each action changes the target-speed level and picks a turn direction.

``meta`` follows highway-env's ``DiscreteMetaAction`` (same order and names):

====  ========  ====================================================================
 id   name      effect on the commands for the coming step
====  ========  ====================================================================
 0    LEFT      keep the target speed; turn left:  ``omega = +turn_rate``
 1    IDLE      keep the target speed; drive straight: ``omega = 0``
 2    RIGHT     keep the target speed; turn right: ``omega = -turn_rate``
 3    FASTER    next higher level of ``target_speeds`` (saturates); ``omega = 0``
 4    SLOWER    next lower level of ``target_speeds`` (saturates); ``omega = 0``
====  ========  ====================================================================

How a turn is commanded is the ``turn_model``:

* ``rate`` (the default): LEFT and RIGHT command the turn rate ``omega = +-turn_rate`` [rad/s],
  the control of the paper's six-wheel differential drive (eq. 2), at any speed: a turn at the
  slowest level is tight, and with a speed level of 0 the robot turns on the spot. Nothing keeps
  the follower's steady circle in reach, so the hitch angle can grow past
  ``robot.max_hitch_angle``: a jackknife, which the env reports as a follower-safety event.
* ``arc``: LEFT and RIGHT drive an arc of ``turn_radius`` at every speed,
  ``omega = +-v / turn_radius``; the radius must clear the steady-circle limit
  ``sqrt(cane_length^2 - hitch_offset^2)`` (checked at construction). ``env/actions=arc``
  reproduces results measured with this model.

The speed ``v`` moves towards the target speed at most ``robot.max_accel`` [m/s^2] and the turn
rate towards its command at most ``robot.max_angular_accel`` [rad/s^2] (an arc's commands change
by less than that in a step, so its turns are exact).

``lattice`` is every combination of a speed-level change in ``(-1, 0, +1)`` with a turn in
``(left, straight, right)``: 9 actions, ``id = 3 * (change + 1) + turn`` with turn 0 left,
1 straight, 2 right, under the same turn model. The network's output size is
:attr:`ActionSet.n`.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from gdrl.sim.robot import RobotConfig

__all__ = ["ACTION_SETS", "TURN_MODELS", "ActionConfig", "ActionSet", "make_action_set"]


TURN_MODELS = ("rate", "arc")


@dataclass
class ActionConfig:
    kind: str = "meta"  # meta | lattice
    turn_model: str = "rate"  # rate: LEFT/RIGHT command +-turn_rate; arc: +-v / turn_radius
    target_speeds: tuple[float, ...] = (0.12, 0.24, 0.36)  # [m/s] levels FASTER/SLOWER move between
    # [rad/s] rate turns: under half the robot's on-the-spot limit (2 max_speed / width =
    # 1.44 rad/s). Held, no turn rate above v / sqrt(L^2 - h^2) (0.25 rad/s at top speed) has a
    # steady follower circle: LEFT held at 0.6 rad/s jackknifes after 1.9 to 2.5 s (66 to 86
    # degrees of turn), so a corner is turns with straight steps between them
    turn_rate: float = 0.6
    turn_radius: float = 2.0  # [m] arc turns: the path radius of LEFT/RIGHT
    initial_speed_level: int = 0  # index into target_speeds at reset
    # rate turns at a level whose target speed is 0 (a guide that can stop): True spins the
    # robot on the spot, which swings the cane round (phi' = omega (1 + h cos phi / L)) until it
    # jackknifes; False commands no turn there, and the turn rate falls to 0 within
    # robot.max_angular_accel (within the step at the defaults: 2 rad/s^2 x 0.5 s >= 0.6 rad/s)
    turn_at_rest: bool = True

    def validate(self, prefix: str = "env.actions", *, robot: RobotConfig) -> None:
        if self.kind not in ACTION_SETS:
            raise ValueError(
                f"{prefix}.kind: unknown action set {self.kind!r}; choose one of {sorted(ACTION_SETS)}"
            )
        if self.turn_model not in TURN_MODELS:
            raise ValueError(
                f"{prefix}.turn_model: unknown turn model {self.turn_model!r}; choose one of "
                f"{TURN_MODELS}"
            )
        self._validate_speeds(prefix, robot)
        if self.turn_model == "rate" and not 0 < self.turn_rate <= robot.turn_rate_limit:
            raise ValueError(
                f"{prefix}.turn_rate must be in (0, {robot.turn_rate_limit:.3f}] rad/s (the "
                f"robot's max_turn_rate), got {self.turn_rate}"
            )
        limit = robot.turn_radius_limit
        if self.turn_model == "arc" and self.turn_radius < limit:
            raise ValueError(
                f"{prefix}.turn_radius={self.turn_radius} m is below the jackknife limit "
                f"sqrt(cane_length^2 - hitch_offset^2) = {limit:.3f} m: the follower would have no "
                "steady circle"
            )
        if (
            self.turn_model == "arc"
            and robot.steady_hitch_angle(self.turn_radius) >= robot.max_hitch_angle
        ):
            raise ValueError(
                f"{prefix}.turn_radius={self.turn_radius} m: the follower's steady circle has a "
                f"hitch angle of {robot.steady_hitch_angle(self.turn_radius):.3f} rad, past "
                f"robot.max_hitch_angle={robot.max_hitch_angle} rad: a held turn would jackknife"
            )

    def _validate_speeds(self, prefix: str, robot: RobotConfig) -> None:
        speeds = list(self.target_speeds)
        lowest = 0.0 if self.turn_model == "rate" else 1e-9  # an arc needs speed to turn
        if (
            not speeds
            or any(not lowest <= s <= robot.max_speed for s in speeds)
            or speeds != sorted(speeds)
            or speeds[-1] <= 0
        ):
            interval = "[0" if self.turn_model == "rate" else "(0"
            raise ValueError(
                f"{prefix}.target_speeds must be increasing, in {interval}, robot.max_speed="
                f"{robot.max_speed}] m/s; got {speeds}"
            )
        if not 0 <= self.initial_speed_level < len(speeds):
            raise ValueError(
                f"{prefix}.initial_speed_level must index target_speeds, got "
                f"{self.initial_speed_level}"
            )

    @property
    def top_turn_rate(self) -> float:
        """[rad/s] the largest turn rate the actions command (to normalise observations by)."""
        if self.turn_model == "arc":
            return max(self.target_speeds) / self.turn_radius
        return self.turn_rate

    def commanded_turn_rate(self, turn: Tensor, speed: Tensor, target: Tensor | None = None):
        """The turn rate [rad/s] a turn direction ``turn`` (+1 left, 0, -1 right) commands at
        ``speed`` [m/s], both ``(B,)``; ``target``, the level's target speed, holds a pair at
        rest still when ``turn_at_rest`` is off."""
        if self.turn_model == "arc":
            return turn * speed / self.turn_radius
        if not self.turn_at_rest and target is not None:
            turn = torch.where(target > 0, turn, 0.0)
        return turn * self.turn_rate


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
