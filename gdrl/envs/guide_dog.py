"""``GuideDogEnv``: B robot-cane-follower worlds stepped together as tensors (a TorchRL ``EnvBase``)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any, Literal

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from gdrl.envs.actions import ActionConfig, make_action_set
from gdrl.envs.rewards import RewardConfig, RewardContext
from gdrl.sim import kinematics
from gdrl.sim.lidar import beam_angles, lidar_scan
from gdrl.sim.raster import EgocentricRaster
from gdrl.sim.robot import GuidePair, RobotConfig
from gdrl.world.scenarios import CorridorConfig, RandomConfig, build_pool

__all__ = ["CaneSensorConfig", "GuideDogEnv", "LidarConfig"]


@dataclass(frozen=True)
class LidarConfig:
    beams: int = 64  # [count] over 360 degrees, beam 0 ahead, counter-clockwise
    max_range: float = 10.0  # [m] (Table 1)
    noise_std: float = 0.01  # [m] Gaussian range noise
    max_iterations: int = 40  # [count] ray-march iterations, see gdrl.sim.lidar
    compile: bool = False  # fuse the ray march with torch.compile (a few seconds once, ~2x faster)
    observation_range: float | None = (
        None  # [m] vector obs: ranges clipped to this / it; None: max_range
    )


@dataclass(frozen=True)
class CaneSensorConfig:
    noise_std: float = 0.01  # [rad] Gaussian noise of the angle sensors at the cane's base


def _dataclass_from(cls, value, prefix: str):
    """A config dataclass from a mapping (a Hydra node or dict); unknown keys are an error."""
    if value is None:
        return cls()
    if isinstance(value, cls):
        return value
    if not isinstance(value, Mapping):
        raise TypeError(f"{prefix} must be a mapping, got {type(value).__name__}")
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(value) - known)
    if unknown:
        raise ValueError(f"{prefix}: unknown key(s) {unknown}; known keys are {sorted(known)}")
    converted = {
        k: tuple(v) if isinstance(v, Sequence) and not isinstance(v, str) else v
        for k, v in value.items()
    }
    return cls(**converted)


class GuideDogEnv(EnvBase):
    """A guide robot leading a person on a rigid cane through a 2D world, ``B`` worlds at once.

    Each world draws an episode (map, start, goal, local targets) from a pool built once by the
    scenario (:mod:`gdrl.world.scenarios`). Per step, an action picks speed and turn commands
    (:mod:`gdrl.envs.actions`), the pair moves by the tractor-trailer kinematics
    (:mod:`gdrl.sim.kinematics`), robot and follower are checked for collisions, the LiDAR scans
    and the reward is the weighted sum of named terms (:mod:`gdrl.envs.rewards`). Worlds that end
    are reset by TorchRL's partial-reset machinery (``"_reset"``), as part of
    ``step_and_maybe_reset`` and therefore of every collector.

    An episode is ``terminated`` on a robot collision, on reaching the goal, and on a follower
    collision when ``reward.terminate_on_follower_collision``; ``truncated`` after ``max_steps``.

    Specs (``B = batch_size``; ``R = lidar.beams``; ``S = frame_size``):

    * action: ``Categorical(n_actions)``, shape ``(B,)``.
    * observation (``observation="vector"``): ``"observation"`` ``(B, R + 7)`` in [-1, 1]: LiDAR
      ranges / ``lidar.observation_range`` clipped to 1; the follower's position in the robot
      frame computed from the sensed hitch angle / (cane + hitch); speed / v_max; turn rate / its
      max; the local target's direction in the robot frame (cos, sin) and its distance /
      ``lidar.observation_range`` clipped to 1.
    * observation (``observation="frames"``): ``"pixels"`` ``(B, 1, S, S)`` uint8
      (:mod:`gdrl.sim.raster`); :func:`gdrl.make_env` stacks ``frame_stack`` of them with
      ``CatFrames`` into ``"pixels_stack"`` ``(B, frame_stack, S, S)``.
    * ground truth, always: ``robot_pose`` ``(B, 3)``, ``follower_pose`` ``(B, 3)``,
      ``lidar_ranges`` ``(B, R)`` [m], ``hitch_angle`` ``(B, 1)``, ``speed``, ``turn_rate`` ``(B, 1)``,
      ``local_target`` ``(B, 2)``, ``target_index``, ``episode_index``, ``map_index`` ``(B, 1)``,
      ``("collision", "robot")``, ``("collision", "follower")``, ``success`` ``(B, 1)`` bool,
      ``("reward_terms", name)`` ``(B, 1)`` for every term.
    * reward ``(B, 1)``; done, terminated, truncated ``(B, 1)`` bool.

    ``env.reset(TensorDict(start_episode=idx, batch_size=[B]))`` starts world ``i`` in pool episode
    ``idx[i]`` (for fixed evaluation sets); otherwise episodes are drawn at random.

    Every keyword argument has a default and is named as the Hydra env config key.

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
        *,
        batch_size: Sequence[int] | int = (16,),
        device: str | torch.device = "cpu",
        seed: int = 0,
        scenario: Literal["random", "corridor", "map"] = "random",
        scenario_seed: int | None = None,
        pool_size: int = 256,
        map_size: Sequence[int] = (100, 100),
        resolution: float = 0.2,
        safety_margin: float = 0.3,
        random: Mapping | RandomConfig | None = None,
        corridor: Mapping | CorridorConfig | None = None,
        map_file: str | None = None,
        start: Sequence[float] | None = None,
        goal: Sequence[float] | None = None,
        observation: Literal["vector", "frames"] = "vector",
        frame_size: int = 64,
        frame_extent: float = 12.8,
        frame_stack: int = 4,
        dt: float = 0.5,
        substeps: int = 4,
        max_steps: int = 300,
        target_spacing: float = 2.0,
        target_radius: float = 0.5,
        collide_cane: bool = False,
        robot: Mapping | RobotConfig | None = None,
        lidar: Mapping | LidarConfig | None = None,
        cane_sensor: Mapping | CaneSensorConfig | None = None,
        actions: Mapping | ActionConfig | None = None,
        reward: Mapping | RewardConfig | None = None,
    ) -> None:
        batch_size = torch.Size([batch_size] if isinstance(batch_size, int) else batch_size)
        if len(batch_size) != 1 or batch_size[0] < 1:
            raise ValueError(f"env.batch_size must be [B] with B >= 1, got {list(batch_size)}")
        if observation not in ("vector", "frames"):
            raise ValueError(
                f"env.observation: unknown observation {observation!r}; choose vector or frames"
            )
        if frame_stack < 1:
            raise ValueError(f"env.frame_stack must be >= 1, got {frame_stack}")
        for name, value in (("dt", dt), ("target_radius", target_radius), ("max_steps", max_steps)):
            if not value > 0:
                raise ValueError(f"env.{name} must be > 0, got {value}")
        super().__init__(device=device, batch_size=batch_size)
        self.robot = _dataclass_from(RobotConfig, robot, "env.robot")
        self.lidar = _dataclass_from(LidarConfig, lidar, "env.lidar")
        self.cane_sensor = _dataclass_from(CaneSensorConfig, cane_sensor, "env.cane_sensor")
        self.action_config = _dataclass_from(ActionConfig, actions, "env.actions")
        self.reward_config = _dataclass_from(RewardConfig, reward, "reward")
        self.robot.validate("env.robot")
        if self.lidar.beams < 1 or not self.lidar.max_range > 0 or self.lidar.noise_std < 0:
            raise ValueError(
                f"env.lidar: need beams >= 1, max_range > 0, noise_std >= 0; got {self.lidar}"
            )
        if self.cane_sensor.noise_std < 0:
            raise ValueError(
                f"env.cane_sensor.noise_std must be >= 0, got {self.cane_sensor.noise_std}"
            )
        self._observation_range = self.lidar.observation_range or self.lidar.max_range
        if not 0 < self._observation_range <= self.lidar.max_range:
            raise ValueError(
                f"env.lidar.observation_range must be in (0, max_range={self.lidar.max_range}], "
                f"got {self.lidar.observation_range}"
            )
        self.observation_kind = observation
        self.frame_stack = frame_stack
        self.scenario = scenario
        self.dt = dt
        self.substeps = substeps
        self.max_steps = max_steps
        self.target_radius = target_radius

        self.pair = GuidePair(
            self.robot, spacing=resolution / 2, collide_cane=collide_cane, device=self.device
        )
        if self.robot.max_speed * dt > self.pair.min_extent / 2:
            raise ValueError(
                f"env.dt={dt} s: a step of robot.max_speed * dt = {self.robot.max_speed * dt:.3f} m "
                f"exceeds half the smallest body extent ({self.pair.min_extent / 2:.3f} m); "
                "collisions could be missed (tunnelling)"
            )
        self._init_actions()
        self.reward_terms = self.reward_config.resolve()
        self.pool = build_pool(
            scenario,
            pair=GuidePair(self.robot, spacing=resolution / 2, collide_cane=collide_cane),
            pool_size=pool_size,
            seed=seed if scenario_seed is None else scenario_seed,
            map_size=map_size,
            resolution=resolution,
            safety_margin=safety_margin,
            target_spacing=target_spacing,
            random=_dataclass_from(RandomConfig, random, "env.random"),
            corridor=_dataclass_from(CorridorConfig, corridor, "env.corridor"),
            map_file=map_file,
            start=start,
            goal=goal,
            device=self.device,
        )
        self.beams = beam_angles(self.lidar.beams, device=self.device)
        # The scan at each episode's start is a constant: cast once, so a partial reset is a gather.
        self._start_scans = self._scan(self.pool.start, self.pool.map_index, noise=False)
        if observation == "frames":
            reach = self.robot.hitch + self.robot.cane_length + self.robot.follower_radius
            if reach > frame_extent / 2:
                raise ValueError(
                    f"env.robot.cane_length={self.robot.cane_length} m is too long for "
                    f"env.frame_extent={frame_extent} m: the follower ({reach:.2f} m behind the "
                    f"robot) would be outside the frame; make frame_extent > {2 * reach:.2f} m"
                )
            self.raster = EgocentricRaster(
                size=frame_size,
                extent=frame_extent,
                num_beams=self.lidar.beams,
                max_range=self.lidar.max_range,
                follower_radius=self.robot.follower_radius,
                target_radius=0.3,
                device=self.device,
            )
        self._frame_size = frame_size
        self._make_specs()
        self._init_state()
        self.set_seed(seed)

    # ----------------------------------------------------------------------------------- setup
    def _init_actions(self) -> None:
        cfg = self.action_config
        self.action_set = make_action_set(cfg.kind).to(self.device)
        speeds = list(cfg.target_speeds)
        if (
            not speeds
            or any(not 0 < s <= self.robot.max_speed for s in speeds)
            or speeds != sorted(speeds)
        ):
            raise ValueError(
                f"env.actions.target_speeds must be increasing, in (0, robot.max_speed="
                f"{self.robot.max_speed}] m/s; got {speeds}"
            )
        if not 0 <= cfg.initial_speed_level < len(speeds):
            raise ValueError(
                f"env.actions.initial_speed_level must index target_speeds, got {cfg.initial_speed_level}"
            )
        limit = self.pair.turn_radius_limit()
        if cfg.turn_radius < limit:
            raise ValueError(
                f"env.actions.turn_radius={cfg.turn_radius} m is below the jackknife limit "
                f"sqrt(cane_length^2 - hitch_offset^2) = {limit:.3f} m: the follower would have no "
                "steady circle"
            )
        self.target_speeds = torch.tensor(speeds, device=self.device)
        self.min_speed, self.max_speed = speeds[0], speeds[-1]
        self.max_turn_rate = self.max_speed / cfg.turn_radius

    def _make_specs(self) -> None:
        b = self.batch_size
        r = self.lidar.beams
        obs: dict[str, Any] = {}
        if self.observation_kind == "vector":
            obs["observation"] = Bounded(-1.0, 1.0, (*b, r + 7), device=self.device)
        else:
            s = self._frame_size
            obs["pixels"] = Bounded(0, 255, (*b, 1, s, s), dtype=torch.uint8, device=self.device)

        def flag():
            return Categorical(2, (*b, 1), dtype=torch.bool, device=self.device)

        def real(*shape):
            return Unbounded((*b, *shape), device=self.device)

        def index():
            return Unbounded((*b, 1), dtype=torch.long, device=self.device)

        obs.update(
            robot_pose=real(3),
            follower_pose=real(3),
            lidar_ranges=Bounded(0.0, self.lidar.max_range, (*b, r), device=self.device),
            hitch_angle=real(1),
            speed=real(1),
            turn_rate=real(1),
            local_target=real(2),
            target_index=index(),
            episode_index=index(),
            map_index=index(),
            success=flag(),
            collision=Composite(robot=flag(), follower=flag(), shape=b, device=self.device),
            reward_terms=Composite(
                {name: real(1) for name in self.reward_terms}, shape=b, device=self.device
            ),
        )
        self.observation_spec = Composite(obs, shape=b, device=self.device)
        self.action_spec = Categorical(self.action_set.n, b, device=self.device)
        self.reward_spec = Unbounded((*b, 1), device=self.device)
        self.done_spec = Composite(
            done=flag(), terminated=flag(), truncated=flag(), shape=b, device=self.device
        )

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

    def _set_seed(self, seed: int | None) -> None:
        self.rng = torch.Generator(device=self.device)
        self.rng.manual_seed(int(seed) if seed is not None else torch.seed())

    # --------------------------------------------------------------------------------- sensing
    def _scan(self, poses, map_index, *, noise: bool = True):
        return lidar_scan(
            self.pool.grids,
            map_index,
            poses,
            self.beams,
            self.lidar.max_range,
            noise_std=self.lidar.noise_std if noise else 0.0,
            generator=self.rng if noise else None,
            max_iterations=self.lidar.max_iterations,
            compile=self.lidar.compile,
        )

    def _add_range_noise(self, ranges):
        if self.lidar.noise_std <= 0:
            return ranges
        noise = torch.randn(ranges.shape, generator=self.rng, device=self.device)
        return (ranges + self.lidar.noise_std * noise).clamp(0.0, self.lidar.max_range)

    def _current_target(self):
        return self.pool.targets[self._episode, self._target_index]

    def _observe(self, out: dict[str, Any]) -> dict[str, Any]:
        """Adds the observation and ground truth of the current internal state to ``out``."""
        state, ranges = self._state, self._lidar_ranges
        phi = kinematics.hitch_angle(state)
        sensed = phi
        if self.cane_sensor.noise_std > 0:
            noise = torch.randn(phi.shape, generator=self.rng, device=self.device)
            sensed = phi + self.cane_sensor.noise_std * noise
        # The follower in the robot frame from the sensed hitch angle (not from ground truth).
        h, length = self.robot.hitch, self.robot.cane_length
        follower_rel = torch.stack(
            (-h - length * torch.cos(sensed), length * torch.sin(sensed)), dim=-1
        )
        target = self._current_target()
        cos, sin = torch.cos(state[:, 2]), torch.sin(state[:, 2])
        delta = target - state[:, :2]
        target_rel = torch.stack(
            (cos * delta[:, 0] + sin * delta[:, 1], -sin * delta[:, 0] + cos * delta[:, 1]), dim=-1
        )
        if self.observation_kind == "vector":
            distance = target_rel.norm(dim=-1).clamp_min(1e-6)
            out["observation"] = torch.cat(
                (
                    (ranges / self._observation_range).clamp(max=1.0),
                    follower_rel / (length + h),
                    (self._speed / self.max_speed).unsqueeze(-1),
                    (self._turn_rate / self.max_turn_rate).unsqueeze(-1),
                    target_rel / distance.unsqueeze(-1),  # direction (cos, sin) in the robot frame
                    (distance / self._observation_range).clamp(max=1.0).unsqueeze(-1),
                ),
                dim=-1,
            )
        else:
            out["pixels"] = self.raster.render(ranges, follower_rel, target_rel)
        out.update(
            robot_pose=state[:, :3].clone(),
            follower_pose=self.pair.follower_pose(state),
            lidar_ranges=ranges,
            hitch_angle=phi.unsqueeze(-1),
            speed=self._speed.unsqueeze(-1).clone(),
            turn_rate=self._turn_rate.unsqueeze(-1).clone(),
            local_target=target,
            target_index=self._target_index.unsqueeze(-1).clone(),
            episode_index=self._episode.unsqueeze(-1).clone(),
            map_index=self.pool.map_index[self._episode].unsqueeze(-1),
        )
        return out

    # -------------------------------------------------------------------------------- reset/step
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
        scans = self._add_range_noise(self._start_scans[self._episode])
        self._lidar_ranges = torch.where(mask.unsqueeze(-1), scans, self._lidar_ranges)

        false = torch.zeros(n, 1, dtype=torch.bool, device=self.device)
        out = self._observe({})
        out.update(
            done=false,
            terminated=false.clone(),
            truncated=false.clone(),
            success=false.clone(),
            collision={"robot": false.clone(), "follower": false.clone()},
            reward_terms={
                name: torch.zeros(n, 1, device=self.device) for name in self.reward_terms
            },
        )
        return TensorDict(out, batch_size=self.batch_size, device=self.device)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action").reshape(-1).long()
        acts = self.action_set
        levels = len(self.target_speeds) - 1
        self._speed_level = (self._speed_level + acts.speed_change[action]).clamp(0, levels)
        max_change = self.robot.max_accel * self.dt
        change = (self.target_speeds[self._speed_level] - self._speed).clamp(
            -max_change, max_change
        )
        self._speed = self._speed + change
        self._turn_rate = acts.turn[action] * self._speed / self.action_config.turn_radius

        old_xy = self._state[:, :2]
        target_before = self._current_target()
        self._state = kinematics.step(
            self._state,
            self._speed,
            self._turn_rate,
            self.dt,
            cane_length=self.robot.cane_length,
            hitch_offset=self.robot.hitch,
            substeps=self.substeps,
        )
        self._steps = self._steps + 1
        new_xy = self._state[:, :2]
        map_index = self.pool.map_index[self._episode]
        contact = self.pair.contacts(self.pool.grids, map_index, self._state)
        robot_hit, follower_hit = contact["robot"], contact["follower"]

        distance_before = (target_before - old_xy).norm(dim=-1)
        distance_after = (target_before - new_xy).norm(dim=-1)
        is_last = self._target_index >= self.pool.num_targets[self._episode] - 1
        # A local target also counts once passed: the robot is nearer the next target than this
        # one is. With a 2 m turn radius, a target missed by a little would otherwise cost a loop.
        # The goal must be reached (within target_radius).
        following = self.pool.targets[
            self._episode, (self._target_index + 1).clamp(max=self.pool.targets.shape[1] - 1)
        ]
        passed = (following - new_xy).norm(dim=-1) < (following - target_before).norm(dim=-1)
        reached = (distance_after <= self.target_radius) | (passed & ~is_last)
        goal = reached & is_last & ~robot_hit
        self._target_index = torch.where(
            reached & ~is_last, self._target_index + 1, self._target_index
        )
        target = self._current_target()
        to_target = target - new_xy
        heading_error = kinematics.wrap_angle(
            torch.atan2(to_target[:, 1], to_target[:, 0]) - self._state[:, 2]
        )
        self._lidar_ranges = self._scan(self._state[:, :3], map_index)

        follower_xy = self.pair.follower_pose(self._state)[:, :2]
        follower_ends = follower_hit & self.reward_config.terminate_on_follower_collision
        terminated = robot_hit | goal | follower_ends
        truncated = (self._steps >= self.max_steps) & ~terminated
        ctx = RewardContext(
            speed=self._speed,
            turn_rate=self._turn_rate,
            min_speed=self.min_speed,
            max_speed=self.max_speed,
            dt=self.dt,
            robot_collision=robot_hit,
            follower_collision=follower_hit,
            heading_error=heading_error,
            target_reached=reached,
            goal_reached=goal,
            target_distance_before=distance_before,
            target_distance_after=distance_after,
            hitch_angle=kinematics.hitch_angle(self._state),
            robot_in_margin=contact["robot_in_margin"],
            follower_in_margin=contact["follower_in_margin"],
            state=self._state,
            follower_position=follower_xy,
            lidar_ranges=self._lidar_ranges,
        )
        terms = {name: fn(ctx).reshape(-1, 1).float() for name, fn in self.reward_terms.items()}
        reward = torch.zeros(self.batch_size[0], 1, device=self.device)
        for name, weight in self.reward_config.weights.items():
            reward = reward + weight * terms[name]

        out = self._observe({})
        out.update(
            reward=reward,
            done=(terminated | truncated).unsqueeze(-1),
            terminated=terminated.unsqueeze(-1),
            truncated=truncated.unsqueeze(-1),
            success=(goal & ~follower_ends).unsqueeze(-1),
            collision={"robot": robot_hit.unsqueeze(-1), "follower": follower_hit.unsqueeze(-1)},
            reward_terms=terms,
        )
        return TensorDict(out, batch_size=self.batch_size, device=self.device)

    # ----------------------------------------------------------------------------------- extras
    @property
    def n_actions(self) -> int:
        return self.action_set.n

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(batch_size={list(self.batch_size)}, scenario={self.scenario!r}, "
            f"observation={self.observation_kind!r}, episodes={self.pool.num_episodes}, "
            f"actions={self.action_config.kind!r}, device={self.device})"
        )
