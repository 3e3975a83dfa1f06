"""The settings of a guide-dog world, written once: these dataclasses are ``GuideDogEnv``'s
keyword arguments and the schema of Hydra's ``env`` group (see :mod:`gdrl.config`), so
``gdrl.GuideDogEnv()`` is the world of the default config and the YAML files state only what
differs from it.

Every value with a unit says it; every dataclass checks itself with ``validate(prefix)``, naming
the key that is wrong.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from gdrl.envs.actions import ActionConfig
from gdrl.envs.observations import OBSERVATION_TYPES
from gdrl.sim.crowd import PedestrianConfig
from gdrl.sim.followers import FollowerConfig
from gdrl.sim.kernels import BACKENDS
from gdrl.sim.perturbations import PerturbationConfig
from gdrl.sim.robot import RobotConfig
from gdrl.world.buildings import FloorplanConfig
from gdrl.world.passages import DoorwayConfig, JunctionConfig
from gdrl.world.scenarios import SCENARIOS, START_CLEARANCES, CorridorConfig, RandomConfig

__all__ = [
    "CaneSensorConfig", "GuideDogConfig", "LidarConfig", "from_mapping", "resolve_config"
]  # fmt: skip


@dataclass
class LidarConfig:
    """The 2D LiDAR (:mod:`gdrl.sim.lidar`)."""

    beams: int = 64  # [count] over 360 degrees, beam 0 ahead, counter-clockwise
    max_range: float = 10.0  # [m] (Table 1)
    noise_std: float = 0.01  # [m] Gaussian range noise
    max_iterations: int = 40  # [count] ray-march iterations (exact on the default maps)
    # torch.compile the tensor march once per process, where it runs (env.backend torch, or auto
    # without the kernels); a failed compile warns and runs eagerly
    compile: bool = True
    # [m] vector observation: ranges (and the target distance) clipped to this, divided by it;
    # None: max_range
    observation_range: float | None = 4.0

    @property
    def obs_range(self) -> float:
        """[m] the range the vector observation is normalised by."""
        return self.observation_range or self.max_range

    def validate(self, prefix: str = "env.lidar") -> None:
        if self.beams < 1 or not self.max_range > 0 or self.noise_std < 0:
            raise ValueError(
                f"{prefix}: need beams >= 1, max_range > 0, noise_std >= 0; got {self}"
            )
        if self.max_iterations < 1:
            raise ValueError(f"{prefix}.max_iterations must be >= 1, got {self.max_iterations}")
        if not 0 < self.obs_range <= self.max_range:
            raise ValueError(
                f"{prefix}.observation_range must be in (0, max_range={self.max_range}], "
                f"got {self.observation_range}"
            )


@dataclass
class CaneSensorConfig:
    """The angle sensors at the cane's base, from which the robot knows the hitch angle."""

    noise_std: float = 0.01  # [rad] Gaussian noise

    def validate(self, prefix: str = "env.cane_sensor") -> None:
        if self.noise_std < 0:
            raise ValueError(f"{prefix}.noise_std must be >= 0, got {self.noise_std}")


@dataclass
class GuideDogConfig:
    """A guide-dog world: ``GuideDogEnv(**fields)`` and Hydra's ``env`` node, key for key.

    Scenario settings (``random``, ``corridor``, ``map_file``, ``start``, ``goal``) are described
    in :mod:`gdrl.world.scenarios`, the robot in :class:`gdrl.sim.robot.RobotConfig`, the actions
    in :mod:`gdrl.envs.actions`.
    """

    batch_size: list[int] = field(default_factory=lambda: [64])  # [worlds] stepped together
    device: str = "cpu"  # cpu | cuda | cuda:N
    seed: int = 0  # the env's torch.Generator: episode draws and sensor noise
    scenario: str = "random"  # random | corridor | junction | doorway | floorplan | map | mixed
    scenario_seed: int | None = None  # seed of the set of maps; None: seed
    pool_size: int = 256  # [episodes] built once (maps, for random/corridor); worlds draw from them
    map_size: list[int] = field(default_factory=lambda: [100, 100])  # [cells] rows, cols
    resolution: float = 0.2  # [m/cell]: the paper's 20 m x 20 m map
    safety_margin: float = 0.3  # [m] obstacle inflation (the paper's dotted zones), for planning
    # drawn starts: "margin" puts robot, cane and follower outside the inflated zone; "contact"
    # asks only that robot and follower be collision-free (gdrl.world.scenarios)
    start_clearance: str = "margin"
    random: RandomConfig = field(default_factory=RandomConfig)
    corridor: CorridorConfig = field(default_factory=CorridorConfig)
    junction: JunctionConfig = field(default_factory=JunctionConfig)  # gdrl.world.passages
    doorway: DoorwayConfig = field(default_factory=DoorwayConfig)  # gdrl.world.passages
    floorplan: FloorplanConfig = field(default_factory=FloorplanConfig)  # gdrl.world.buildings
    # scenario=mixed: the share of each generated scenario in the pool (weights, normalised)
    # which drawn episodes the lattice oracle (gdrl.baselines.feasibility) must find a plan for,
    # the others replaced by new draws: auto (floorplan ones), all, or none
    feasibility: str = "auto"
    # where the local targets lie: grid (along the global path, the grid's shortest path inflated
    # by safety_margin) or lattice (along the pair's own route, the lattice oracle's plan, on
    # which by the model the person clears the jambs too; every episode then needs a plan, so
    # the oracle checks all drawn ones: gdrl.baselines.routes)
    route: str = "grid"
    mixture: dict[str, float] = field(default_factory=lambda: {"random": 1.0, "corridor": 1.0})
    # scenario=map: a ROS map_server YAML (PGM/PNG image), or a directory of them to draw from
    map_file: str | None = None
    start: list[float] | None = None  # scenario=map: [x, y, yaw] [m, m, rad]
    goal: list[float] | None = None  # scenario=map: [x, y] [m]
    observation: str = "vector"  # vector | frames | any registered in gdrl.envs.observations
    observed_targets: int = 1  # [count] vector: the current local target and the next K - 1
    observed_pedestrians: int = 3  # [count] vector_pedestrians: the nearest K pedestrians
    # vector_pedestrians: whom the robot sees; scan: within lidar.observation_range and in the
    # LiDAR's line of sight (the beam towards them not stopped by a wall short of them); all:
    # everyone, walls or not
    pedestrian_visibility: str = "scan"
    # [observations] vector kinds: the last K observation vectors side by side (TorchRL's
    # CatFrames, the oldest first), so a policy can see motion in the scans; 1: the last alone
    observation_history: int = 1
    frame_size: int = 64  # [px] frames: side of the egocentric image
    frame_extent: float = 12.8  # [m] frames: side of the area the image covers
    frame_stack: int = 4  # [frames] stacked with TorchRL's CatFrames (frames only)
    # frames: also the pair's state as numbers, "pair_state" (B, 4): the follower's position in
    # the robot frame (from the sensed hitch angle) / (cane + hitch), speed and turn rate / their
    # top levels, which the image shows only coarsely (a 0.2 m grid) or not at all
    frame_pair_state: bool = False
    dt: float = 0.5  # [s] decision period
    substeps: int = 4  # [count] RK4 steps of the follower per dt
    max_steps: int = 300  # [steps] time limit (truncation): 150 s
    target_spacing: float = 2.0  # [m] between local targets along the global path
    target_radius: float = 0.5  # [m] a local target (and the goal) counts as reached within this
    collide_cane: bool = False  # also check the cane segment, as part of the follower
    # the hot loops (LiDAR march, frames raster, body-point collisions): "auto" numba's fused
    # kernels where available (gdrl.sim.kernels), else the tensor code; "kernel" insists on the
    # kernels, "torch" runs the tensor reference
    backend: str = "auto"
    robot: RobotConfig = field(default_factory=RobotConfig)
    lidar: LidarConfig = field(default_factory=LidarConfig)
    cane_sensor: CaneSensorConfig = field(default_factory=CaneSensorConfig)
    actions: ActionConfig = field(default_factory=ActionConfig)
    pedestrians: PedestrianConfig = field(default_factory=PedestrianConfig)
    follower: FollowerConfig = field(default_factory=FollowerConfig)  # the person's motion
    perturbations: PerturbationConfig = field(default_factory=PerturbationConfig)  # faults

    @property
    def worlds(self) -> int:
        return int(self.batch_size[0])

    def _validate_observation(self, prefix: str) -> None:
        """The observation's settings: its kind, what it reads, its history and stack."""
        if self.observation not in OBSERVATION_TYPES:
            raise ValueError(
                f"{prefix}.observation: unknown observation {self.observation!r}; "
                f"choose one of {sorted(OBSERVATION_TYPES)}"
            )
        if self.observed_pedestrians < 1:
            raise ValueError(
                f"{prefix}.observed_pedestrians must be >= 1, got {self.observed_pedestrians}"
            )
        if self.pedestrian_visibility not in ("scan", "all"):
            raise ValueError(
                f"{prefix}.pedestrian_visibility must be scan or all, got "
                f"{self.pedestrian_visibility!r}"
            )
        if self.observation_history < 1:
            raise ValueError(
                f"{prefix}.observation_history must be >= 1, got {self.observation_history}"
            )
        if self.observation_history > 1 and self.observation == "frames":
            raise ValueError(
                f"{prefix}.observation_history is for vector observations; frames stack "
                f"{prefix}.frame_stack frames"
            )
        if self.frame_pair_state and self.observation != "frames":
            raise ValueError(
                f"{prefix}.frame_pair_state is for frames; {self.observation!r} has the pair's "
                "state in its vector already"
            )
        if self.observed_targets < 1:
            raise ValueError(f"{prefix}.observed_targets must be >= 1, got {self.observed_targets}")
        if self.frame_stack < 1:
            raise ValueError(f"{prefix}.frame_stack must be >= 1, got {self.frame_stack}")

    def validate(self, prefix: str = "env") -> None:
        """Checks every setting that needs no map; the scenario checks its own when it builds."""
        if len(self.batch_size) != 1 or self.batch_size[0] < 1:
            raise ValueError(f"{prefix}.batch_size must be [B] with B >= 1, got {self.batch_size}")
        if self.scenario not in SCENARIOS:
            raise ValueError(
                f"{prefix}.scenario: unknown scenario {self.scenario!r}; choose one of {SCENARIOS}"
            )
        self._validate_observation(prefix)
        if self.start_clearance not in START_CLEARANCES:
            raise ValueError(
                f"{prefix}.start_clearance must be one of {START_CLEARANCES}, "
                f"got {self.start_clearance!r}"
            )
        if self.feasibility not in ("auto", "all", "none"):
            raise ValueError(
                f"{prefix}.feasibility must be auto, all or none, got {self.feasibility!r}"
            )
        if self.route not in ("grid", "lattice"):
            raise ValueError(f"{prefix}.route must be grid or lattice, got {self.route!r}")
        if self.backend not in BACKENDS:
            raise ValueError(f"{prefix}.backend must be one of {BACKENDS}, got {self.backend!r}")
        for name in ("dt", "target_radius", "max_steps", "substeps", "pool_size", "resolution"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{prefix}.{name} must be > 0, got {getattr(self, name)}")
        self.robot.validate(f"{prefix}.robot")
        self.lidar.validate(f"{prefix}.lidar")
        self.cane_sensor.validate(f"{prefix}.cane_sensor")
        self.actions.validate(f"{prefix}.actions", robot=self.robot)
        self.random.validate(f"{prefix}.random")
        self.corridor.validate(f"{prefix}.corridor")
        self.junction.validate(f"{prefix}.junction")
        self.doorway.validate(f"{prefix}.doorway")
        self.floorplan.validate(f"{prefix}.floorplan")
        self.pedestrians.validate(f"{prefix}.pedestrians")
        self.follower.validate(f"{prefix}.follower", self.robot)
        self.perturbations.validate(f"{prefix}.perturbations")
        if self.follower.model != "rigid" and self.pedestrians.count:
            raise ValueError(
                f"{prefix}.follower.model={self.follower.model}: the crowd models read the rigid "
                "cane's follower; use follower.model=rigid with pedestrians"
            )
        gain = self.perturbations.speed_gain[1]  # wheels that slip forwards carry it further
        step = self.robot.max_speed * gain * self.dt
        if step > self.robot.min_extent / 2:
            raise ValueError(
                f"{prefix}.dt={self.dt} s: a step of robot.max_speed * dt"
                f"{' * perturbations.speed_gain' if gain != 1 else ''} = {step:.3f} m exceeds "
                f"half the smallest body extent ({self.robot.min_extent / 2:.3f} m); collisions "
                "could be missed (tunnelling)"
            )
        self.follower.check_step(f"{prefix}.follower", self.dt, self.robot.min_extent / 2)
        arcs = self.actions
        swing = 2 * max(arcs.target_speeds) / arcs.turn_radius  # [rad/s] LEFT at top speed to RIGHT
        if arcs.turn_model == "arc" and self.robot.angular_accel_limit * self.dt < swing:
            raise ValueError(
                f"{prefix}.robot.max_angular_accel: arcs of {arcs.turn_radius} m switch the turn "
                f"rate by up to {swing:.3f} rad/s in a step, more than max_angular_accel * dt = "
                f"{self.robot.angular_accel_limit * self.dt:.3f} rad/s allows; the arcs would not "
                "be arcs"
            )
        reach = self.robot.hitch + self.robot.cane_length + self.robot.follower_radius
        if self.observation == "frames" and reach > self.frame_extent / 2:
            raise ValueError(
                f"{prefix}.robot.cane_length={self.robot.cane_length} m is too long for "
                f"{prefix}.frame_extent={self.frame_extent} m: the follower ({reach:.2f} m behind "
                f"the robot) would be outside the frame; make frame_extent > {2 * reach:.2f} m"
            )


def from_mapping(cls, value: Any, prefix: str):
    """A config dataclass ``cls`` from a mapping (a dict or a Hydra node), nested dataclasses
    included; an instance passes through. Unknown keys are an error naming ``prefix.key``."""
    if value is None:
        return cls()
    if isinstance(value, cls):
        return value
    if not isinstance(value, Mapping):
        raise TypeError(f"{prefix} must be a mapping, got {type(value).__name__}")
    hints = typing.get_type_hints(cls)
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(value) - known)
    if unknown:
        raise ValueError(f"{prefix}: unknown key(s) {unknown}; known keys are {sorted(known)}")
    converted = {}
    for key, item in value.items():
        if dataclasses.is_dataclass(hints[key]):
            item = from_mapping(hints[key], item, f"{prefix}.{key}")
        elif isinstance(item, Sequence) and not isinstance(item, str):
            item = _sequence_type(hints[key])(item)
        converted[key] = item
    return cls(**converted)


def resolve_config(config: GuideDogConfig | Mapping | None, overrides: Mapping) -> GuideDogConfig:
    """``config`` (default: :class:`GuideDogConfig`) with the keyword ``overrides`` applied."""
    if not isinstance(config, GuideDogConfig):
        config = from_mapping(GuideDogConfig, config, "env")
    if not overrides:
        return config
    overrides = dict(overrides)
    if isinstance(overrides.get("batch_size"), int):
        overrides["batch_size"] = [overrides["batch_size"]]
    for key, value in overrides.items():  # a nested mapping changes only the keys it names
        current = getattr(config, key, None)
        if dataclasses.is_dataclass(current) and isinstance(value, Mapping):
            overrides[key] = {**dataclasses.asdict(current), **value}
    given = from_mapping(GuideDogConfig, overrides, "env")  # checks and converts every key
    return dataclasses.replace(config, **{k: getattr(given, k) for k in overrides})


def _sequence_type(hint) -> type:
    """``tuple`` for a field annotated ``tuple[...]`` (or ``tuple[...] | None``), else ``list``:
    a config node's lists become what the dataclass holds, so configs compare equal."""
    for option in (hint, *typing.get_args(hint)):
        if typing.get_origin(option) is tuple:
            return tuple
    return list
