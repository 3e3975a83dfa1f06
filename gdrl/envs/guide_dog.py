"""``GuideDogEnv``: B robot-cane-follower worlds stepped together as tensors (a TorchRL ``EnvBase``)."""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

import torch
from tensordict import TensorDictBase
from torch import Tensor
from torchrl.envs import EnvBase

from gdrl.envs.actions import make_action_set
from gdrl.envs.config import (
    CaneSensorConfig,
    GuideDogConfig,
    LidarConfig,
    from_mapping,
    resolve_config,
)
from gdrl.envs.observations import OBSERVATION_TYPES
from gdrl.envs.pools import ScenarioPools
from gdrl.envs.resets import StepContinuingResets, observe_rows, reset_rows
from gdrl.envs.rewards import PEDESTRIAN_TERMS, RewardConfig, RewardContext
from gdrl.envs.sensing import Sensing
from gdrl.envs.specs import guide_dog_specs
from gdrl.envs.targets import TargetProgress, advance_targets
from gdrl.envs.views import StateViews
from gdrl.sim import kinematics
from gdrl.sim.followers import cane_points, make_follower
from gdrl.sim.lidar import beam_angles
from gdrl.sim.perturbations import Perturbations
from gdrl.sim.robot import GuidePair
from gdrl.world.pool import ScenarioPool

__all__ = ["CaneSensorConfig", "GuideDogConfig", "GuideDogEnv", "LidarConfig"]


class GuideDogEnv(StepContinuingResets, StateViews, Sensing, ScenarioPools, EnvBase):
    """A guide robot leading a person on a rigid cane through a 2D world, ``B`` worlds at once.

    Each world draws an episode (map, start, goal, local targets) from a pool built once by the
    scenario (:mod:`gdrl.world.scenarios`). A step runs in stages, as HighwayEnv's do:
    :meth:`_apply_action` (speed and turn commands, :mod:`gdrl.envs.actions`), :meth:`_move`
    (tractor-trailer kinematics, :mod:`gdrl.sim.kinematics`), :meth:`_contacts`,
    :meth:`_advance_targets`, :meth:`_sense` (LiDAR and cane sensor), :meth:`_end_conditions`
    and :meth:`_rewards` (the weighted sum of named terms, :mod:`gdrl.envs.rewards`). Worlds that
    end are reset by TorchRL's partial-reset machinery (``"_reset"``), as part of
    ``step_and_maybe_reset`` and therefore of every collector.

    An episode is ``terminated`` on a robot collision, on reaching the goal, on a follower
    collision when ``reward.terminate_on_follower_collision`` and on a jackknife (the hitch angle
    past ``robot.max_hitch_angle``) when ``reward.terminate_on_jackknife``; ``truncated`` after
    ``max_steps``.

    Args:
        config: a :class:`~gdrl.envs.config.GuideDogConfig` (or a mapping of its keys); every
            setting, its default and its unit is documented there. Default: the world of the
            default Hydra config, ``conf/env/guide_dog.yaml``.
        reward: a :class:`~gdrl.envs.rewards.RewardConfig` or a mapping; default ``paper``.
        pool: the episodes to run, as they are (a frozen suite's, :mod:`gdrl.bench`); default:
            drawn from ``scenario`` (``pool_size`` episodes) and checked (``feasibility``).
        **overrides: any :class:`GuideDogConfig` key, e.g. ``batch_size=[8]``,
            ``scenario="corridor"``, ``robot={"cane_length": 1.2}``.

    Specs (``B = batch_size``; ``R = lidar.beams``):

    * action: ``Categorical(n_actions)``, shape ``(B,)``.
    * observation: the keys of the observation kind ``observation`` (:mod:`gdrl.envs.observations`):
      ``"observation"`` ``(B, R + 7)`` for ``vector``, ``"pixels"`` ``(B, 1, S, S)`` uint8 for
      ``frames`` (:func:`gdrl.make_env` stacks them into ``"pixels_stack"``), and ``"pair_state"``
      ``(B, 4)`` beside them with ``frame_pair_state``.
    * ground truth, always: ``robot_pose`` ``(B, 3)``, ``follower_pose`` ``(B, 3)``,
      ``lidar_ranges`` ``(B, R)`` [m], ``hitch_angle`` ``(B, 1)``, ``speed``, ``turn_rate`` ``(B, 1)``,
      ``local_target`` ``(B, 2)``, ``target_index``, ``episode_index``, ``map_index`` ``(B, 1)``,
      ``("collision", "robot")``, ``("collision", "follower")``, ``("collision", "jackknife")``,
      ``success`` ``(B, 1)`` bool,
      ``("reward_terms", name)`` ``(B, 1)`` for every term.
    * reward ``(B, 1)``; done, terminated, truncated ``(B, 1)`` bool.

    ``env.reset(TensorDict(start_episode=idx, batch_size=[B]))`` starts world ``i`` in pool episode
    ``idx[i]`` (for fixed evaluation sets); otherwise episodes are drawn at random.

    Example:
        >>> import gdrl
        >>> env = gdrl.GuideDogEnv(batch_size=[8], scenario="corridor", pool_size=8)
        >>> td = env.rollout(5)
        >>> td["next", "robot_pose"].shape
        torch.Size([8, 5, 3])
    """

    batch_locked = True

    def __init__(
        self,
        config: GuideDogConfig | Mapping | None = None,
        *,
        reward: RewardConfig | Mapping | None = None,
        pool: ScenarioPool | None = None,
        **overrides: Any,
    ) -> None:
        cfg = resolve_config(config, overrides)
        cfg.validate("env")
        self.reward_config = from_mapping(RewardConfig, reward, "reward")
        self.reward_terms = self.reward_config.resolve()
        if not cfg.pedestrians.count:  # a static world emits no pedestrian term it does not weigh
            weighted = self.reward_config.weights
            for name in set(PEDESTRIAN_TERMS) - set(weighted):
                self.reward_terms.pop(name, None)
        super().__init__(device=cfg.device, batch_size=torch.Size(cfg.batch_size))
        self.config = cfg
        pair = GuidePair(cfg.robot, spacing=cfg.resolution / 2, collide_cane=cfg.collide_cane)
        self._pair_template = pair
        # a given pool (a frozen suite's, gdrl.bench) is used as it is: not drawn, not checked
        # (env.route still puts its targets along the pair's routes)
        given = pool is not None
        self.pool = pool if given else self.draw_pool(cfg.scenario, cfg.pool_size, self.pool_seed)
        self.pair = pair.to(self.device)
        self._collision_keys = ("robot", "follower", "jackknife") + ("pedestrian",) * (
            cfg.pedestrians.count > 0
        )
        self._init_actions()
        n = self.batch_size[0]
        # the person behind the cane (env.follower) and the robot's faults (env.perturbations)
        self.follower = make_follower(cfg.follower, cfg.robot, n, self.device)
        if cfg.perturbations.active:
            acts = self.action_set  # a late command's place is held by "keep going"
            idle = int(((acts.speed_change == 0) & (acts.turn == 0)).nonzero()[0, 0])
            self.perturb = Perturbations(cfg.perturbations, n, idle, self.device)
        self._bodies = None  # the robot and person without the cane, for a non-rigid person
        if not self.follower.rigid and pair.collide_cane:
            self._bodies = copy.copy(self.pair)
            self._bodies.collide_cane = False
        self.observation_type = OBSERVATION_TYPES[cfg.observation](
            cfg,
            speed_scale=self.max_speed,
            turn_rate_scale=self.max_turn_rate,
            device=self.device,
        )
        self.beams = beam_angles(cfg.lidar.beams, device=self.device)
        self.use_pool(self.pool)
        # what the lattice oracle rejected and replaced (env.feasibility; gdrl.envs.pools)
        self.feasibility = None if given else self.check_feasibility(cfg.feasibility)
        self.routes = self.plan_routes(cfg.route)  # env.route; a given pool's too
        self._make_specs()
        self._init_state()
        self.set_seed(cfg.seed)

    # ------------------------------------------------------------------------- settings, setup
    @property
    def robot(self):
        return self.config.robot

    @property
    def lidar(self) -> LidarConfig:
        return self.config.lidar

    @property
    def cane_sensor(self) -> CaneSensorConfig:
        return self.config.cane_sensor

    @property
    def action_config(self):
        return self.config.actions

    @property
    def observation_kind(self) -> str:
        return self.config.observation

    @property
    def scenario(self) -> str:
        return self.config.scenario

    @property
    def frame_stack(self) -> int:
        return self.config.frame_stack

    @property
    def dt(self) -> float:
        return self.config.dt

    @property
    def max_steps(self) -> int:
        return self.config.max_steps

    @property
    def target_radius(self) -> float:
        return self.config.target_radius

    @property
    def n_actions(self) -> int:
        return self.action_set.n

    def _init_actions(self) -> None:
        cfg = self.action_config
        self.action_set = make_action_set(cfg.kind).to(self.device)
        self.target_speeds = torch.tensor(list(cfg.target_speeds), device=self.device)
        self.min_speed, self.max_speed = cfg.target_speeds[0], cfg.target_speeds[-1]
        self.max_turn_rate = cfg.top_turn_rate

    def _make_specs(self) -> None:
        specs = guide_dog_specs(self)
        self.observation_spec, self.action_spec, self.reward_spec, self.done_spec = specs

    def _init_state(self) -> None:
        n, dev = self.batch_size[0], self.device
        self._state = torch.zeros(n, 4, device=dev)
        self._speed = torch.zeros(n, device=dev)
        self._turn_rate = torch.zeros(n, device=dev)
        self._speed_level = torch.zeros(n, dtype=torch.long, device=dev)
        self._episode = torch.zeros(n, dtype=torch.long, device=dev)
        self._target_index = torch.zeros(n, dtype=torch.long, device=dev)
        self._steps = torch.zeros(n, dtype=torch.long, device=dev)
        self._lidar_ranges = torch.zeros(n, self.lidar.beams, device=dev)
        self._observation = None  # the last observation kind's output, for partial resets
        self._last_step = self._reset_basis = None  # no step to continue (StepContinuingResets)

    def _set_seed(self, seed: int | None) -> None:
        self.rng = torch.Generator(device=self.device)
        self.rng.manual_seed(int(seed) if seed is not None else torch.seed())

    def _observe(self, rows: Tensor | None = None) -> dict[str, Any]:
        """The observation (of the worlds ``rows`` only, if given) and the ground truth."""
        state = self._state
        phi = self._hitch_angle()
        target = self._current_target()
        percept, last = self._percept(phi), self._observation
        self._observation = observe_rows(self.observation_type.observe, percept, rows, last)
        out = dict(self._observation)
        out.update(
            robot_pose=state[:, :3].clone(),
            follower_pose=self._follower_pose(),
            lidar_ranges=self._lidar_ranges,
            hitch_angle=phi.unsqueeze(-1),
            speed=self._speed.unsqueeze(-1).clone(),
            turn_rate=self._turn_rate.unsqueeze(-1).clone(),
            local_target=target,
            target_index=self._target_index.unsqueeze(-1).clone(),
            episode_index=self._episode.unsqueeze(-1).clone(),
            map_index=self._map_index().unsqueeze(-1),
        )
        if self.crowd is not None:
            out.update(self.crowd.truth(self.pair, state))
        return out

    # ----------------------------------------------------------------------------------- reset
    STEP_RESULTS = ("done", "terminated", "truncated", "success", "collision", "reward_terms")

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        n = self.batch_size[0]
        reset = None if tensordict is None else tensordict.get("_reset", None)
        mask = (
            torch.ones(n, dtype=torch.bool, device=self.device)
            if reset is None
            else reset.reshape(n).to(self.device)
        )
        drawn = torch.randint(self.pool.num_episodes, (n,), generator=self.rng, device=self.device)
        # Not "episode_index": that is an output, and a full step's data passed back to reset
        # must not pin worlds to their old episodes.
        chosen = None if tensordict is None else tensordict.get("start_episode", None)
        if chosen is not None:  # a fixed evaluation set: reset world i into pool episode chosen[i]
            drawn = chosen.reshape(n).to(self.device).long() % self.pool.num_episodes
        self._episode = torch.where(mask, drawn, self._episode)
        start = self.pool.start[self._episode]
        self._state = torch.where(mask.unsqueeze(-1), self.pair.straight_state(start), self._state)
        level = self.action_config.initial_speed_level
        self._speed_level = torch.where(mask, level, self._speed_level)
        self._speed = torch.where(mask, self.target_speeds[level], self._speed)
        self._turn_rate = torch.where(mask, 0.0, self._turn_rate)
        self._target_index = torch.where(mask, 0, self._target_index)
        self._steps = torch.where(mask, 0, self._steps)
        self.follower.reset(mask, self._state, self._speed, self.rng)
        if self.perturb is not None:
            self.perturb.reset(mask, self.rng)
        scans = self._start_scans[self._episode]
        if self.crowd is not None:
            crowd, reach = self.crowd, self.lidar.max_range
            index, goal = self.pool.map_index[self._episode], self.pool.goal[self._episode]
            placed = crowd.reset(mask, index, self.pair, self._state, self.rng, goal)
            seen = crowd.occlude(self._state[placed], self.beams, scans[placed], reach, placed)
            scans = scans.index_put((placed,), seen)
        scans = self._add_range_noise(scans)
        self._lidar_ranges = torch.where(mask.unsqueeze(-1), scans, self._lidar_ranges)

        rows = reset_rows(None if reset is None else mask)
        return self._reset_output(self._observe(rows), rows, reset)

    def _step_results_at_reset(self) -> dict[str, Any]:
        """A full reset's done flags, success, collisions and reward terms: all zero."""
        n = self.batch_size[0]
        false = torch.zeros(n, 1, dtype=torch.bool, device=self.device)
        return dict(
            done=false,
            terminated=false.clone(),
            truncated=false.clone(),
            success=false.clone(),
            collision={k: false.clone() for k in self._collision_keys},
            reward_terms={
                name: torch.zeros(n, 1, device=self.device) for name in self.reward_terms
            },
        )

    # ------------------------------------------------------------------------------------ step
    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action").reshape(-1).long()
        self._apply_action(action if self.perturb is None else self.perturb.delayed(action))
        old_state = self._state
        old_xy = self._move()
        if self.crowd is not None:
            map_index = self.pool.map_index[self._episode]
            self.crowd.walk(self.dt, self.pair, old_state, self._state, map_index, self.rng)
        contact = self._contacts()
        progress = self._advance_targets(old_xy, robot_hit=contact["robot"])
        self._sense()
        terminated, truncated, success = self._end_conditions(contact, progress)
        terms, reward = self._rewards(self._reward_context(contact, progress))
        out = self._observe()
        out.update(
            reward=reward,
            done=(terminated | truncated).unsqueeze(-1),
            terminated=terminated.unsqueeze(-1),
            truncated=truncated.unsqueeze(-1),
            success=success.unsqueeze(-1),
            collision={k: contact[k].unsqueeze(-1) for k in self._collision_keys},
            reward_terms=terms,
        )
        return self._step_output(out)

    def _apply_action(self, action: Tensor) -> None:
        """Speed level, speed and turn rate of ``(B,)`` actions (see :meth:`commands`)."""
        self._speed_level, self._speed, self._turn_rate = self.commands(
            self._speed_level, self._speed, self._turn_rate, action
        )

    def commands(self, level: Tensor, speed: Tensor, turn_rate: Tensor, action: Tensor):
        """The speed level, speed [m/s] and turn rate [rad/s] after ``action``, for any batch of
        worlds (a planner's rollouts too): speed and turn rate move towards their commands within
        ``robot.max_accel`` and ``robot.max_angular_accel``. A pure function of its inputs."""
        acts = self.action_set
        level = (level + acts.speed_change[action]).clamp(0, len(self.target_speeds) - 1)
        max_change = self.robot.max_accel * self.dt
        speed = speed + (self.target_speeds[level] - speed).clamp(-max_change, max_change)
        target = self.target_speeds[level]
        command = self.action_config.commanded_turn_rate(acts.turn[action], speed, target)
        max_turn_change = self.robot.angular_accel_limit * self.dt
        # clamp, not an addition: a command within reach is met exactly (arcs stay exact arcs)
        return level, speed, command.clamp(turn_rate - max_turn_change, turn_rate + max_turn_change)

    def _move(self) -> Tensor:
        """Moves the pair by one ``dt``; returns the robot's position before, ``(B, 2)``."""
        old_state, speed, turn_rate = self._state, self._speed, self._turn_rate
        if self.perturb is not None:  # wheel slip: the pair moves less than commanded
            speed, turn_rate = speed * self.perturb.speed_gain, turn_rate * self.perturb.turn_gain
        self._state = kinematics.step(
            old_state,
            speed,
            turn_rate,
            self.dt,
            cane_length=self.robot.cane_length,
            hitch_offset=self.robot.hitch,
            substeps=self.config.substeps,
            backend=self.config.backend,
        )
        self._steps = self._steps + 1
        self.follower.step(old_state, self._state, self.dt, self.rng)
        return old_state[:, :2]

    def _contacts(self) -> dict[str, Tensor]:
        grids, state, backend = self.pool.grids, self._state, self.config.backend
        follower, map_index = self._follower_pose(), self._map_index()
        bodies = self.pair if self._bodies is None else self._bodies
        contact = bodies.contacts(grids, map_index, state, backend=backend, follower_pose=follower)
        if self._bodies is not None:  # the cane from the hitch to wherever the person is
            index, inside = grids.flat_index(
                map_index, cane_points(self.pair, state, follower[:, :2])
            )
            for key, cells in (
                ("follower", grids.occupied),
                ("follower_in_margin", grids.inflated),
            ):
                contact[key] = contact[key] | (cells.reshape(-1)[index] | ~inside).any(dim=-1)
        contact["jackknife"] = self._hitch_angle().abs() > self.robot.max_hitch_angle
        if self.crowd is not None:
            contact.update(self.crowd.contacts(self.pair, self._state))
        return contact

    def contacts(
        self, state: Tensor, map_index: Tensor, *, margins: bool = True, cane: bool = False
    ):
        """Collisions (``robot``, ``follower``) and, with ``margins``, margin-zone entries
        (``*_in_margin``) of the bodies, and the ``jackknife`` (the hitch angle past
        ``robot.max_hitch_angle``), ``(B,)`` bool each, for pair states ``(B, 4)`` on maps
        ``map_index`` ``(B,)``: a pure function, for a planner's rollouts (the env's step reads
        the same, with what it already knows of its state). With ``cane`` the cane counts as
        the follower's whatever ``collide_cane``, as the safety rule counts it."""
        pair = self.pair.with_cane() if cane else self.pair
        if margins:
            contact = pair.contacts(self.pool.grids, map_index, state, backend=self.config.backend)
        else:
            robot, follower = pair.collisions(
                self.pool.grids, map_index, state, backend=self.config.backend
            )
            contact = {"robot": robot, "follower": follower}
        contact["jackknife"] = kinematics.hitch_angle(state).abs() > self.robot.max_hitch_angle
        return contact

    def _advance_targets(self, old_xy: Tensor, *, robot_hit: Tensor) -> TargetProgress:
        """Moves each world on to its next local target once the current one is reached."""
        progress = advance_targets(
            self.pool,
            self._episode,
            self._target_index,
            old_xy,
            self._state[:, :2],
            radius=self.target_radius,
            robot_hit=robot_hit,
        )
        self._target_index = progress.index
        return progress

    def _end_conditions(self, contact, progress: TargetProgress):
        """``(terminated, truncated, success)``, ``(B,)`` bool each."""
        rules = self.reward_config
        follower_ends = (contact["follower"] & rules.terminate_on_follower_collision) | (
            contact["jackknife"] & rules.terminate_on_jackknife
        )
        if self.crowd is not None and rules.terminate_on_pedestrian_collision:
            touched = contact["pedestrian"]
            if not rules.terminate_on_follower_pedestrian_collision:
                touched = contact["robot_pedestrian_clearance"] < 0
            follower_ends = follower_ends | touched
        terminated = contact["robot"] | progress.goal | follower_ends
        truncated = (self._steps >= self.max_steps) & ~terminated
        return terminated, truncated, progress.goal & ~follower_ends

    def _reward_context(self, contact, progress: TargetProgress) -> RewardContext:
        return RewardContext.of_step(
            state=self._state,
            speed=self._speed,
            turn_rate=self._turn_rate,
            speeds=(self.min_speed, self.max_speed),
            dt=self.dt,
            contact=contact,
            progress=progress,
            target=self._current_target(),
            follower_position=self._follower_pose()[:, :2],
            hitch_angle=self._hitch_angle(),
            max_hitch_angle=self.robot.max_hitch_angle,
            lidar_ranges=self._lidar_ranges,
        )

    def _rewards(self, ctx: RewardContext) -> tuple[dict[str, Tensor], Tensor]:
        """Every named term ``(B, 1)`` and the reward, the sum of each times its weight."""
        terms = {name: fn(ctx).reshape(-1, 1).float() for name, fn in self.reward_terms.items()}
        reward = torch.zeros(self.batch_size[0], 1, device=self.device)
        for name, weight in self.reward_config.weights.items():
            reward = reward + weight * terms[name]
        return terms, reward

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(batch_size={list(self.batch_size)}, scenario={self.scenario!r}, "
            f"observation={self.observation_kind!r}, episodes={self.pool.num_episodes}, "
            f"actions={self.action_config.kind!r}, device={self.device})"
        )
