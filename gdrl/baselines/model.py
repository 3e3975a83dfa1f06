"""The env's own dynamics as a model a planner rolls out: one decision step of any batch of
robot-cane-follower pairs, with the same functions the env steps its worlds with
(:meth:`GuideDogEnv.commands`, :func:`gdrl.sim.kinematics.step`, :meth:`GuideDogEnv.contacts`,
:func:`gdrl.envs.targets.advance_targets`), so a plan made on it is what the env will do. Its
contacts count the cane as the follower's, as the safety rule does whether or not the env checks
it (``env.collide_cane``): :func:`unsafe` is what a planner must avoid."""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torch import Tensor

from gdrl.envs.targets import TargetProgress, advance_targets
from gdrl.sim import kinematics

__all__ = ["model_move", "model_state", "model_step", "unsafe"]


def model_state(td: TensorDictBase, env) -> TensorDict:
    """The model state of the worlds in an env output ``td``: ``state`` ``(B, 4)`` (robot pose and
    cane heading), ``speed``, ``turn_rate``, ``level`` (the speed level) and ``target`` (the
    current local target), ``(B,)`` each."""
    speed = td["speed"][:, 0]
    # the speed reaches its level every step under the default limits: the level is the nearest
    level = (td["speed"] - env.target_speeds).abs().argmin(-1)
    return TensorDict(
        {
            "state": torch.cat((td["robot_pose"], td["follower_pose"][:, 2:]), dim=-1),
            "speed": speed,
            "turn_rate": td["turn_rate"][:, 0],
            "level": level,
            "target": td["target_index"][:, 0].long(),
        },
        batch_size=td.batch_size,
        device=td.device,
    )


def model_move(env, current: TensorDict, action: Tensor) -> tuple[Tensor, ...]:
    """The pair's motion alone in one ``env.dt`` under ``action`` ``(B,)``, no map: the speed
    level, speed, turn rate and pair state ``(B, 4)`` after it."""
    level, speed, turn_rate = env.commands(
        current["level"], current["speed"], current["turn_rate"], action
    )
    state = kinematics.step(
        current["state"],
        speed,
        turn_rate,
        env.dt,
        cane_length=env.robot.cane_length,
        hitch_offset=env.robot.hitch,
        substeps=env.config.substeps,
        backend=env.config.backend,  # the env's own path, so that plans replay exactly
    )
    return level, speed, turn_rate, state


def model_step(
    env, current: TensorDict, action: Tensor, episode: Tensor, *, margins: bool = True
) -> tuple[TensorDict, dict[str, Tensor], TargetProgress]:
    """One ``env.dt`` of the pairs ``current`` ``(B,)`` under ``action`` ``(B,)`` in pool episodes
    ``episode`` ``(B,)``: the next model state, the contacts (``robot``, ``follower`` with the
    cane, ``jackknife`` and, with ``margins``, ``*_in_margin``) and the progress along the
    local targets."""
    level, speed, turn_rate, state = model_move(env, current, action)
    contact = env.contacts(state, env.pool.map_index[episode], margins=margins, cane=True)
    progress = advance_targets(
        env.pool,
        episode,
        current["target"],
        current["state"][:, :2],
        state[:, :2],
        radius=env.target_radius,
        robot_hit=contact["robot"],
    )
    nxt = TensorDict(
        {
            "state": state,
            "speed": speed,
            "turn_rate": turn_rate,
            "level": level,
            "target": progress.index,
        },
        batch_size=current.batch_size,
        device=current.device,
    )
    return nxt, contact, progress


def unsafe(contact: dict[str, Tensor]) -> Tensor:
    """``(B,)``: whether a model step's ``contact`` breaks the safety rule on the map: the robot,
    the follower or the cane touched an obstacle, or the pair jackknifed."""
    return contact["robot"] | contact["follower"] | contact["jackknife"]
