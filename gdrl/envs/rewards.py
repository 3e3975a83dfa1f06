"""Reward terms, HighwayEnv style: named terms, each times the config weight of the same name.

The total reward is ``sum(weights[name] * term(ctx))``; every term (weighted or not) goes out with
every step under ``("reward_terms", name)``, so an ablation is one weight set to zero and the
evaluation can read, say, follower collisions from an agent that was never penalised for them.

Built-in terms (all ``(B,)`` float tensors):

====================  ======================================================  ==================
 name                 value                                                   paper
====================  ======================================================  ==================
 speed                ``(v - v_min) / (v_max - v_min)`` in ``[0, 1]``          eq. 4, ``a1``
 robot_collision      1 when the robot's footprint touches an obstacle          eq. 4, ``a2``
 follower_collision   1 when the follower (and cane, if checked) touches one    eq. 4, ``a3``
 jackknife            1 when the hitch angle exceeds ``robot.max_hitch_angle``
 hitch_in_margin      1 while the hitch angle is past ``HITCH_MARGIN`` below that
                      limit: the jackknife's warning, as the inflated zone is the
                      collision's (unweighted by default)
 heading              ``cos`` of the angle from the heading to the target:      §3.1
                      +1 aligned, falling to -1 as the angle grows
 target_reached       1 on the step a local target is reached                  §4 green stars
 goal_reached         1 on the step the goal is reached
 progress             metres gained towards the current target / ``v_max dt``
 robot_in_margin      1 while the robot's footprint is in the inflated zone    Fig. 6 dotted
                      (within ``safety_margin`` of an obstacle)                 zones
 follower_in_margin   1 while the follower's disc (and cane) is in it
 pedestrian_collision 1 when the robot or the follower touches a pedestrian
 pedestrian_proximity 1 while a pedestrian is within 0.2 m of either (CrowdNav's
                      discomfort distance)
 robot_pedestrian_*   ``collision`` and ``proximity`` of the robot alone
 follower_pedestrian_* the same of the follower alone: the guided person's own
                      contact and personal space
====================  ======================================================  ==================

The pedestrian terms go out only in worlds with pedestrians (``env.pedestrians.count > 0``)
or when weighted.

Adding a term without editing gdrl: write ``fn(ctx: RewardContext) -> Tensor`` of shape ``(B,)``,
then either decorate it with :func:`register_reward_term` (imported before the env is built) or
name it in the reward config (``reward.custom_terms.NAME: {_target_: pkg.mod.fn, _partial_: true}``),
and give it a weight, ``reward.weights.NAME``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import torch
from torch import Tensor

from gdrl.sim.kinematics import wrap_angle

__all__ = [
    "DISCOMFORT_DISTANCE",
    "HITCH_MARGIN",
    "PEDESTRIAN_TERMS",
    "REWARD_TERMS",
    "RewardConfig",
    "RewardContext",
    "RewardFunction",
    "register_reward_term",
]


@dataclass
class RewardContext:
    """What a reward term may read, for ``B`` worlds after the step. Shapes ``(B,)`` unless noted.

    ``state`` is ``(B, 4)`` ``(x1, y1, theta1, theta2)``; ``follower_position`` ``(B, 2)``;
    ``lidar_ranges`` ``(B, beams)`` [m]. An env subclass that senses more (pedestrians, say)
    subclasses this context and fills its own fields in ``_reward_context``.
    """

    speed: Tensor  # [m/s]
    turn_rate: Tensor  # [rad/s]
    min_speed: float  # [m/s]
    max_speed: float  # [m/s]
    dt: float  # [s]
    robot_collision: Tensor  # bool
    follower_collision: Tensor  # bool
    jackknife: Tensor  # bool, the hitch angle past robot.max_hitch_angle
    heading_error: Tensor  # [rad] in (-pi, pi]
    target_reached: Tensor  # bool
    goal_reached: Tensor  # bool
    target_distance_before: Tensor  # [m] to the target that was current before the step
    target_distance_after: Tensor  # [m] to that same target after the step
    hitch_angle: Tensor  # [rad]
    robot_in_margin: Tensor  # bool, robot footprint in the inflated zone
    follower_in_margin: Tensor  # bool, follower disc (and cane) in the inflated zone
    state: Tensor
    follower_position: Tensor
    lidar_ranges: Tensor
    # with pedestrians (env.pedestrians.count > 0): whether the robot or the follower touches
    # one, and the smallest gap [m] between either body and any pedestrian
    pedestrian_collision: Tensor | None = None
    pedestrian_clearance: Tensor | None = None
    # and each body's own smallest gap [m] to a pedestrian
    robot_pedestrian_clearance: Tensor | None = None
    follower_pedestrian_clearance: Tensor | None = None
    # [rad] robot.max_hitch_angle, the jackknife's limit (None: a context without one)
    max_hitch_angle: float | None = None

    @classmethod
    def of_step(
        cls,
        *,
        state,
        speed,
        turn_rate,
        speeds,
        dt,
        contact,
        progress,
        target,
        hitch_angle=None,
        max_hitch_angle=None,
        **sensed,
    ) -> RewardContext:
        """The context of an env step: pair ``state`` ``(B, 4)``, commands, the
        ``(min, max)`` target ``speeds``, the step's ``contact`` flags and target ``progress``
        (:class:`~gdrl.envs.targets.TargetProgress`), the current local ``target`` ``(B, 2)``,
        and ``follower_position`` and ``lidar_ranges``; ``hitch_angle`` ``(B,)``: the angle to
        the person (default: the rigid cane's, from ``state``); ``max_hitch_angle`` [rad]: the
        jackknife's limit."""
        to_target = target - state[:, :2]
        heading_error = wrap_angle(torch.atan2(to_target[:, 1], to_target[:, 0]) - state[:, 2])
        return cls(
            speed=speed,
            turn_rate=turn_rate,
            min_speed=speeds[0],
            max_speed=speeds[1],
            dt=dt,
            robot_collision=contact["robot"],
            follower_collision=contact["follower"],
            jackknife=contact["jackknife"],
            heading_error=heading_error,
            target_reached=progress.reached,
            goal_reached=progress.goal,
            target_distance_before=progress.distance_before,
            target_distance_after=progress.distance_after,
            hitch_angle=wrap_angle(state[:, 2] - state[:, 3])
            if hitch_angle is None
            else hitch_angle,
            robot_in_margin=contact["robot_in_margin"],
            follower_in_margin=contact["follower_in_margin"],
            state=state,
            pedestrian_collision=contact.get("pedestrian"),
            pedestrian_clearance=contact.get("pedestrian_clearance"),
            robot_pedestrian_clearance=contact.get("robot_pedestrian_clearance"),
            follower_pedestrian_clearance=contact.get("follower_pedestrian_clearance"),
            max_hitch_angle=max_hitch_angle,
            **sensed,
        )


RewardFunction = Callable[[RewardContext], Tensor]
REWARD_TERMS: dict[str, RewardFunction] = {}


def register_reward_term(name: str) -> Callable[[RewardFunction], RewardFunction]:
    """Decorator: makes ``fn`` available to every env as the reward term ``name``."""

    def decorate(fn: RewardFunction) -> RewardFunction:
        if name in REWARD_TERMS and REWARD_TERMS[name] is not fn:
            raise ValueError(f"reward term {name!r} is already registered")
        REWARD_TERMS[name] = fn
        return fn

    return decorate


@register_reward_term("speed")
def speed(ctx: RewardContext) -> Tensor:
    span = max(ctx.max_speed - ctx.min_speed, 1e-9)
    return ((ctx.speed - ctx.min_speed) / span).clamp(0.0, 1.0)


@register_reward_term("robot_collision")
def robot_collision(ctx: RewardContext) -> Tensor:
    return ctx.robot_collision.float()


@register_reward_term("follower_collision")
def follower_collision(ctx: RewardContext) -> Tensor:
    return ctx.follower_collision.float()


@register_reward_term("jackknife")
def jackknife(ctx: RewardContext) -> Tensor:
    return ctx.jackknife.float()


HITCH_MARGIN = 0.35  # [rad] (20 degrees): how far below the jackknife limit hitch_in_margin starts


@register_reward_term("hitch_in_margin")
def hitch_in_margin(ctx: RewardContext) -> Tensor:
    """1 while the hitch angle is past ``HITCH_MARGIN`` below ``robot.max_hitch_angle`` (and so
    at a jackknife too): a cost that comes before the jackknife does, as ``robot_in_margin``'s
    comes before a contact (0 in a context without the limit)."""
    if ctx.max_hitch_angle is None:
        return torch.zeros_like(ctx.speed)
    return (ctx.hitch_angle.abs() > max(ctx.max_hitch_angle - HITCH_MARGIN, 0.0)).float()


@register_reward_term("heading")
def heading(ctx: RewardContext) -> Tensor:
    return torch.cos(ctx.heading_error)


@register_reward_term("target_reached")
def target_reached(ctx: RewardContext) -> Tensor:
    return ctx.target_reached.float()


@register_reward_term("goal_reached")
def goal_reached(ctx: RewardContext) -> Tensor:
    return ctx.goal_reached.float()


@register_reward_term("progress")
def progress(ctx: RewardContext) -> Tensor:
    gained = ctx.target_distance_before - ctx.target_distance_after
    return (gained / (ctx.max_speed * ctx.dt)).clamp(-1.0, 1.0)


@register_reward_term("robot_in_margin")
def robot_in_margin(ctx: RewardContext) -> Tensor:
    return ctx.robot_in_margin.float()


@register_reward_term("follower_in_margin")
def follower_in_margin(ctx: RewardContext) -> Tensor:
    return ctx.follower_in_margin.float()


DISCOMFORT_DISTANCE = 0.2  # [m] CrowdNav's personal-space distance of a pedestrian
# emitted with pedestrians
PEDESTRIAN_TERMS = (
    "pedestrian_collision",
    "pedestrian_proximity",
    "robot_pedestrian_collision",
    "robot_pedestrian_proximity",
    "follower_pedestrian_collision",
    "follower_pedestrian_proximity",
)


@register_reward_term("pedestrian_collision")
def pedestrian_collision(ctx: RewardContext) -> Tensor:
    if ctx.pedestrian_collision is None:
        return torch.zeros_like(ctx.speed)
    return ctx.pedestrian_collision.float()


@register_reward_term("pedestrian_proximity")
def pedestrian_proximity(ctx: RewardContext) -> Tensor:
    """1 while a pedestrian is within ``DISCOMFORT_DISTANCE`` of the robot or the follower."""
    if ctx.pedestrian_clearance is None:
        return torch.zeros_like(ctx.speed)
    return (ctx.pedestrian_clearance < DISCOMFORT_DISTANCE).float()


def _within(gap: Tensor | None, distance: float, like: Tensor) -> Tensor:
    """1 where a body's gap to the nearest pedestrian is below ``distance`` (0 without people)."""
    return torch.zeros_like(like) if gap is None else (gap < distance).float()


@register_reward_term("robot_pedestrian_collision")
def robot_pedestrian_collision(ctx: RewardContext) -> Tensor:
    """1 when the robot itself touches a pedestrian."""
    return _within(ctx.robot_pedestrian_clearance, 0.0, ctx.speed)


@register_reward_term("robot_pedestrian_proximity")
def robot_pedestrian_proximity(ctx: RewardContext) -> Tensor:
    """1 while a pedestrian is within ``DISCOMFORT_DISTANCE`` of the robot."""
    return _within(ctx.robot_pedestrian_clearance, DISCOMFORT_DISTANCE, ctx.speed)


@register_reward_term("follower_pedestrian_collision")
def follower_pedestrian_collision(ctx: RewardContext) -> Tensor:
    """1 when the follower (the guided person) touches a pedestrian."""
    return _within(ctx.follower_pedestrian_clearance, 0.0, ctx.speed)


@register_reward_term("follower_pedestrian_proximity")
def follower_pedestrian_proximity(ctx: RewardContext) -> Tensor:
    """1 while a pedestrian is within ``DISCOMFORT_DISTANCE`` of the follower."""
    return _within(ctx.follower_pedestrian_clearance, DISCOMFORT_DISTANCE, ctx.speed)


@dataclass
class RewardConfig:
    """Weights by term name, and whether a follower collision or a jackknife ends the episode.

    ``paper`` (robot + follower, eq. 4 with a3 > 0) is the default; ``robot_only`` sets the
    follower's weights to 0 and lets its collisions and jackknifes pass (they are still recorded). This is also
    the schema of Hydra's ``reward`` group; ``name`` labels the variant in logs and reports.
    """

    name: str = "paper"
    weights: dict[str, float] = field(
        default_factory=lambda: {
            "speed": 0.05,  # a1
            "robot_collision": -1.0,  # -a2
            "follower_collision": -1.0,  # -a3
            "jackknife": -1.0,  # the cane pulling the person sideways hurts them as a wall does
            "heading": 0.02,
            "target_reached": 0.1,
            "goal_reached": 1.0,
            "progress": 0.1,
            "robot_in_margin": -0.02,
            "follower_in_margin": -0.02,
        }
    )
    terminate_on_follower_collision: bool = True
    terminate_on_jackknife: bool = True
    terminate_on_pedestrian_collision: bool = False
    # with terminate_on_pedestrian_collision: whether the follower's own contact ends it too
    # (false: only the robot's, as a robot-only agent lets the follower's wall contacts pass)
    terminate_on_follower_pedestrian_collision: bool = True
    # NAME: a RewardFunction (in Hydra: {_target_: pkg.mod.fn, _partial_: true}, or a dotted path)
    custom_terms: dict[str, Any] = field(default_factory=dict)

    def resolve(self) -> dict[str, RewardFunction]:
        """All terms the env emits (built-in, registered, custom), checking every weight names one."""
        terms = dict(REWARD_TERMS)
        for name, fn in self.custom_terms.items():
            if not callable(fn):
                raise ValueError(f"reward.custom_terms.{name} must be callable, got {fn!r}")
            terms[name] = fn
        unknown = sorted(set(self.weights) - set(terms))
        if unknown:
            raise ValueError(
                f"reward.weights names unknown term(s) {unknown}; known terms are {sorted(terms)} "
                "(add one with reward.custom_terms or gdrl.envs.rewards.register_reward_term)"
            )
        for name, weight in self.weights.items():
            if isinstance(weight, bool) or not isinstance(weight, int | float):
                raise ValueError(f"reward.weights.{name} must be a number, got {weight!r}")
        return terms
