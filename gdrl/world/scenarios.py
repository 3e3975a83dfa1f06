"""Scenarios: the maps, start poses, goals and local targets the worlds are drawn from.

A scenario builds a :class:`ScenarioPool` once, on the host: ``E`` episodes (map, start pose,
goal, global path, local targets) over ``K <= E`` maps. Worlds draw an episode from the pool at
every reset, on the device and without a host sync, so resetting 1024 worlds costs one gather.
The pool's seed fixes the set of maps: a training pool and a held-out pool differ by seed.

* ``random``   -- axis-aligned rectangles on the map (the paper's 100 x 100 training map);
* ``corridor`` -- a narrow corridor of straight segments with 90 degree turns (paper Fig. 5);
* ``map``      -- a ROS map_server map (:mod:`gdrl.world.ros_map`), random or fixed start and goal;
* ``junction`` -- two corridors crossing in a T or an X, the pair turning at the crossing
  (:mod:`gdrl.world.passages.junction`);
* ``doorway``  -- a straight corridor with doors into rooms (:mod:`gdrl.world.passages.doorway`);
* ``floorplan`` -- a furnished building of rooms off corridors, from a room to another
  (:mod:`gdrl.world.buildings`);
* ``mixed``    -- generated episodes in one pool, in the shares of ``mixture`` (default half
  ``random``, half ``corridor``).

A ``junction`` or ``doorway`` episode also holds its map's walkways, the segments its people
walk to and fro with ``env.pedestrians.layout=walkway`` (``ScenarioPool.walkways``).

A drawn start puts the robot, the cane and the follower standing straight behind it outside the
inflated zone (``start_clearance="margin"``, the default): no body starts within
``safety_margin`` of an obstacle, so no episode begins with the cane across a wall or the person
pressed against one. ``start_clearance="contact"`` asks only that the robot and the follower be
collision-free. A fixed ``start`` (``scenario=map``) must be collision-free. Every goal is
outside the inflated zone (or, if fixed, at least outside obstacles).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from gdrl.sim.grid import GridStack
from gdrl.sim.robot import GuidePair
from gdrl.world import difficulty
from gdrl.world.buildings import FloorplanConfig, building_episode, floorplan_map
from gdrl.world.episodes import Episode, MapEpisodes, corridor_episode, fixed_start_random_goal
from gdrl.world.passages import DoorwayConfig, JunctionConfig, doorway_map, junction_map
from gdrl.world.planning import NoPathError, local_targets
from gdrl.world.pool import ScenarioPool, pad_targets
from gdrl.world.ros_map import load_ros_map, map_paths, stack_maps

__all__ = [
    "SCENARIOS",
    "START_CLEARANCES",
    "CorridorConfig",
    "RandomConfig",
    "ScenarioError",
    "ScenarioPool",
    "build_pool",
    "mixture_counts",
]

SCENARIOS = ("random", "corridor", "junction", "doorway", "floorplan", "map", "mixed")
GENERATED = (
    "random",
    "corridor",
    "junction",
    "doorway",
    "floorplan",
)  # what a ``mixed`` pool mixes
START_CLEARANCES = ("margin", "contact")


class ScenarioError(ValueError):
    """A scenario setting that cannot produce valid episodes; the message names the setting."""


def _check_range(bounds, name: str, minimum: float) -> None:
    if len(bounds) != 2 or not minimum <= bounds[0] <= bounds[1]:
        raise ScenarioError(
            f"{name}: expected [low, high] with {minimum} <= low <= high, got {list(bounds)}"
        )


@dataclass
class RandomConfig:
    num_obstacles: tuple[int, int] = (8, 16)  # [count] drawn uniformly per map
    obstacle_size: tuple[float, float] = (0.6, 3.0)  # [m] side lengths, drawn per side
    min_goal_distance: float = 8.0  # [m] shortest-path distance start -> goal

    def validate(self, prefix: str = "env.random") -> None:
        _check_range(self.num_obstacles, f"{prefix}.num_obstacles", 0)
        _check_range(self.obstacle_size, f"{prefix}.obstacle_size", 0)
        if self.min_goal_distance < 0:
            raise ScenarioError(
                f"{prefix}.min_goal_distance must be >= 0, got {self.min_goal_distance}"
            )


@dataclass
class CorridorConfig:
    width: tuple[float, float] = (1.8, 2.6)  # [m] free width, drawn per map
    segments: tuple[int, int] = (3, 5)  # [count] straight pieces, 90 degree turns between
    segment_length: tuple[float, float] = (4.0, 9.0)  # [m] centre-line length of a piece

    def validate(self, prefix: str = "env.corridor") -> None:
        _check_range(self.width, f"{prefix}.width", 0)
        _check_range(self.segments, f"{prefix}.segments", 1)
        _check_range(self.segment_length, f"{prefix}.segment_length", 0)


def _uniform(rng: np.random.Generator, bounds: Sequence[float], name: str) -> float:
    low, high = bounds
    if high < low:
        raise ScenarioError(f"{name}: expected [low, high] with low <= high, got {list(bounds)}")
    return float(rng.uniform(low, high))


def random_map(rng: np.random.Generator, shape, resolution: float, cfg: RandomConfig) -> np.ndarray:
    """A ``(H, W)`` grid of random axis-aligned rectangles inside a one-cell wall."""
    h, w = shape
    grid = np.zeros((h, w), dtype=bool)
    grid[[0, -1], :] = True
    grid[:, [0, -1]] = True
    lo, hi = cfg.num_obstacles
    if lo < 0 or hi < lo:
        raise ScenarioError(f"env.random.num_obstacles: expected 0 <= low <= high, got {[lo, hi]}")
    for _ in range(int(rng.integers(lo, hi + 1))):  # a handful of rectangles per map, at build time
        sx = max(
            1, round(_uniform(rng, cfg.obstacle_size, "env.random.obstacle_size") / resolution)
        )
        sy = max(
            1, round(_uniform(rng, cfg.obstacle_size, "env.random.obstacle_size") / resolution)
        )
        c = int(rng.integers(1, max(2, w - sx)))
        r = int(rng.integers(1, max(2, h - sy)))
        grid[r : r + sy, c : c + sx] = True
    return grid


def corridor_map(
    rng: np.random.Generator, shape, resolution: float, cfg: CorridorConfig
) -> tuple[np.ndarray, np.ndarray, float]:
    """A corridor carved into a full grid; returns ``(grid, centre_line (N, 2) [m], width [m])``."""
    h, w = shape
    size = np.array([w * resolution, h * resolution])
    width = _uniform(rng, cfg.width, "env.corridor.width")
    lo, hi = cfg.segments
    if lo < 1 or hi < lo:
        raise ScenarioError(f"env.corridor.segments: expected 1 <= low <= high, got {[lo, hi]}")
    margin = width / 2 + 2 * resolution
    directions = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    for _attempt in range(200):  # rejection sampling of a polyline that stays on the map
        count = int(rng.integers(lo, hi + 1))
        point = rng.uniform(margin, size - margin)
        heading = int(rng.integers(4))
        line = [point]
        for i in range(count):
            if i:
                heading = (heading + (1 if rng.random() < 0.5 else 3)) % 4
            length = _uniform(rng, cfg.segment_length, "env.corridor.segment_length")
            point = point + length * directions[heading]
            line.append(point)
        line = np.array(line)
        if np.all(line >= margin) and np.all(line <= size - margin):
            break
    else:
        raise ScenarioError(
            f"env.corridor: cannot fit {list(cfg.segments)} segments of "
            f"{list(cfg.segment_length)} m on a {size[0]:.1f} x {size[1]:.1f} m map"
        )
    # Carve: every cell whose centre is within width/2 of the centre line (square corners).
    rows, cols = np.mgrid[0:h, 0:w]
    centres = np.stack(((cols + 0.5) * resolution, (rows + 0.5) * resolution), axis=-1)
    free = np.zeros((h, w), dtype=bool)
    for a, b in itertools.pairwise(line):  # a few segments per map
        low = np.minimum(a, b) - width / 2
        high = np.maximum(a, b) + width / 2
        free |= np.all((centres >= low) & (centres <= high), axis=-1)
    grid = ~free
    grid[[0, -1], :] = True
    grid[:, [0, -1]] = True
    return grid, line, width


def _validate_fixed(maps: MapEpisodes, start, goal) -> None:
    res, (x0, x1, y0, y1) = maps.grids.resolution, maps.grids.extent
    for name, value, size in (("env.start", start, 3), ("env.goal", goal, 2)):
        if value is None:
            continue
        if len(value) != size:
            raise ScenarioError(f"{name}: expected {size} numbers, got {list(value)}")
        if not (x0 <= value[0] < x1 and y0 <= value[1] < y1):
            raise ScenarioError(
                f"{name}={list(value)} is off the map (x in [{x0}, {x1}), y in [{y0}, {y1}) m)"
            )
    if goal is not None:
        row, col = maps.planner.cell_of(goal)
        if maps.occupied[row, col]:
            raise ScenarioError(f"env.goal={list(goal)} is inside an obstacle")
    if start is not None and not maps.pose_is_free(np.asarray([start], dtype=np.float64))[0]:
        raise ScenarioError(
            f"env.start={list(start)}: the robot, or the follower straight behind it on the "
            f"cane, is inside an obstacle (cell size {res} m)"
        )


def build_pool(
    scenario: str,
    *,
    pair: GuidePair,
    pool_size: int,
    seed: int,
    map_size: Sequence[int] = (100, 100),
    resolution: float = 0.2,
    safety_margin: float = 0.3,
    start_clearance: str = "margin",
    target_spacing: float = 2.0,
    random: RandomConfig | None = None,
    corridor: CorridorConfig | None = None,
    junction: JunctionConfig | None = None,
    doorway: DoorwayConfig | None = None,
    floorplan: FloorplanConfig | None = None,
    mixture: dict[str, float] | None = None,
    map_file: str | None = None,
    start: Sequence[float] | None = None,
    goal: Sequence[float] | None = None,
    device: torch.device | str = "cpu",
) -> ScenarioPool:
    """Builds the episode pool of ``scenario`` (see the module docstring)."""
    _check_request(scenario, pool_size, map_size, map_file, start, goal)
    if start_clearance not in START_CLEARANCES:
        raise ScenarioError(
            f"env.start_clearance must be one of {START_CLEARANCES}, got {start_clearance!r}"
        )
    sceneries = {
        "random": random or RandomConfig(),
        "corridor": corridor or CorridorConfig(),
        "junction": junction or JunctionConfig(),
        "doorway": doorway or DoorwayConfig(),
        "floorplan": floorplan or FloorplanConfig(),
    }
    rng = np.random.default_rng(seed)

    def map_episodes(occupied, origin=(0.0, 0.0), res=resolution) -> MapEpisodes:
        grids = GridStack.from_numpy(
            occupied, resolution=res, origin=origin, safety_margin=safety_margin
        )
        return MapEpisodes(occupied, grids, pair, start_clearance)

    if scenario == "map":
        maps, res, origin, episodes = _map_files(
            map_file, map_episodes, rng, pool_size, start, goal, sceneries["random"]
        )
        kinds = ["map"] * len(episodes)
    else:
        shape = (int(map_size[0]), int(map_size[1]))
        counts = {scenario: pool_size}
        if scenario == "mixed":
            counts = mixture_counts(mixture, pool_size)
        maps, episodes, kinds = [], [], []
        for name, count in counts.items():
            more_maps, more = _generated_episodes(
                name, rng, shape, resolution, sceneries[name], count, map_episodes, pair
            )
            for episode in more:
                episode.map_id += len(maps)
            maps, episodes = maps + more_maps, episodes + more
            kinds += [name] * len(more)
        res, origin = resolution, (0.0, 0.0)
    grids = GridStack.from_numpy(
        np.stack(maps), resolution=res, origin=origin, safety_margin=safety_margin, device=device
    )
    return _as_pool(grids, episodes, kinds, pair.robot, target_spacing, device)


def mixture_counts(mixture: dict[str, float] | None, pool_size: int) -> dict[str, int]:
    """Episodes of each generated scenario in a ``mixed`` pool of ``pool_size``: the shares of
    ``mixture`` (weights, normalised; default half ``random``, half ``corridor``), rounded so
    they add up, each at least one."""
    mixture = {"random": 1.0, "corridor": 1.0} if mixture is None else dict(mixture)
    unknown = sorted(set(mixture) - set(GENERATED))
    if unknown or not mixture:
        raise ScenarioError(f"env.mixture: mixes {GENERATED} only, got {sorted(mixture)}")
    if any(not float(w) > 0 for w in mixture.values()):
        raise ScenarioError(f"env.mixture: every weight must be > 0, got {mixture}")
    if pool_size < len(mixture):
        raise ScenarioError(f"env.pool_size={pool_size}: too small to mix {sorted(mixture)}")
    total = sum(float(w) for w in mixture.values())
    names = sorted(mixture)  # a fixed order: the same pool for the same seed
    counts = {n: max(1, round(pool_size * float(mixture[n]) / total)) for n in names[:-1]}
    counts[names[-1]] = pool_size - sum(counts.values())
    if counts[names[-1]] < 1:
        raise ScenarioError(f"env.pool_size={pool_size}: too small to mix {mixture}")
    return counts


def _check_request(scenario, pool_size, map_size, map_file, start, goal) -> None:
    if scenario not in SCENARIOS:
        raise ScenarioError(
            f"env.scenario: unknown scenario {scenario!r}; choose one of {SCENARIOS}"
        )
    if pool_size < 1:
        raise ScenarioError(f"env.pool_size must be >= 1, got {pool_size}")
    if scenario != "map" and (start is not None or goal is not None or map_file is not None):
        raise ScenarioError(
            "env.start, env.goal and env.map_file are used by env.scenario=map only, "
            f"not by scenario={scenario!r}"
        )
    if scenario == "map" and map_file is None:
        raise ScenarioError(
            "env.scenario=map needs env.map_file=PATH.yaml (a ROS map_server YAML) or a "
            "directory of them"
        )
    if len(map_size) != 2 or min(map_size) < 8:
        raise ScenarioError(
            f"env.map_size: expected [rows, cols] of at least 8, got {list(map_size)}"
        )


def _map_files(map_file, map_episodes, rng, pool_size, start, goal, random):
    """The maps of ``map_file`` (one, or a directory's), their resolution and origin, and
    ``pool_size`` episodes on them, shared out evenly between the maps. Several maps share the
    origin ``(0, 0)`` at each one's lower-left pixel (:func:`stack_maps`)."""
    paths = map_paths(map_file)
    if len(paths) == 1:
        ros = load_ros_map(paths[0])
        on_map = map_episodes(ros.occupied, ros.origin, ros.resolution)
        episodes = _map_file_episodes(on_map, rng, pool_size, map_file, start, goal, random)
        return [ros.occupied], ros.resolution, ros.origin, episodes
    if start is not None or goal is not None:
        raise ScenarioError(
            f"env.start and env.goal fix one map's episodes; env.map_file={map_file} holds "
            f"{len(paths)} maps"
        )
    maps = stack_maps([load_ros_map(p) for p in paths])
    res = load_ros_map(paths[0]).resolution
    episodes = []
    for k, path in enumerate(paths):  # a handful of map files, once per pool
        count = pool_size // len(paths) + (k < pool_size % len(paths))
        if count:
            on_map = map_episodes(maps[k], (0.0, 0.0), res)
            for episode in _map_file_episodes(on_map, rng, count, path, None, None, random):
                episode.map_id = k
                episodes.append(episode)
    return list(maps), res, (0.0, 0.0), episodes


def _map_file_episodes(on_map: MapEpisodes, rng, pool_size, map_file, start, goal, random):
    """The episodes on one ROS map: the fixed start and goal, or ``pool_size`` drawn ones."""
    _validate_fixed(on_map, start, goal)
    if start is not None and goal is not None:
        try:
            return [on_map.episode(start[:2], goal, yaw=float(start[2]), drawn=False)]
        except NoPathError as err:
            raise ScenarioError(f"env.start -> env.goal on {map_file}: {err}") from err
    min_goal = 0.0 if goal is not None else random.min_goal_distance
    episodes = []
    for _ in range(pool_size):  # a few hundred plans at most, once per env
        if start is not None:
            episode = fixed_start_random_goal(on_map, rng, start, min_goal)
        else:
            episode = on_map.random_episode(rng, min_goal, goal=goal)
        if episode is None:
            robot = on_map.pair.robot
            what = "start pose" if start is None else "goal"
            raise ScenarioError(
                f"env.map_file={map_file}: no {what} with a path found that passes "
                f"env.start_clearance={on_map.start_clearance!r} "
                f"(robot {robot.length} x {robot.width} m, cane {robot.cane_length} m, "
                f"safety_margin {on_map.grids.safety_margin} m)"
            )
        episodes.append(episode)
    return episodes


def _generated_episodes(scenario, rng, shape, resolution, scenery, pool_size, map_episodes, pair):
    """``pool_size`` maps of a generated scenario with one valid episode each."""
    maps, episodes, attempts = [], [], 0
    while len(episodes) < pool_size:  # one map per episode, built once per env
        attempts += 1
        if attempts > 20 * pool_size + 20:
            raise ScenarioError(
                f"env.scenario={scenario}: could not build valid episodes (tried {attempts - 1} "
                f"maps); make the map larger or the obstacles fewer"
            )
        if scenario == "random":
            occupied = random_map(rng, shape, resolution, scenery)
            episode = map_episodes(occupied).random_episode(
                rng, scenery.min_goal_distance, tries=10
            )
        elif scenario == "corridor":
            occupied, line, width = corridor_map(rng, shape, resolution, scenery)
            episode = corridor_episode(map_episodes(occupied), line, width, pair)
        elif scenario == "floorplan":
            building = floorplan_map(rng, shape, resolution, scenery)
            occupied = building.grid
            episode = building_episode(map_episodes(occupied), building, rng, scenery)
        else:
            passage = _PASSAGES[scenario](rng, shape, resolution, scenery)
            occupied = passage.grid
            episode = corridor_episode(map_episodes(occupied), passage.line, passage.width, pair)
            if episode is not None:
                episode.walkways = passage.walkways
        if episode is None:
            continue
        episode.map_id = len(maps)
        maps.append(occupied)
        episodes.append(episode)
    return maps, episodes


_PASSAGES = {"junction": junction_map, "doorway": doorway_map}


def _as_pool(grids: GridStack, episodes: list[Episode], kinds, robot, target_spacing, device):
    """The episodes as device tensors, local targets padded with the goal, with each one's
    scenario and difficulty (:mod:`gdrl.world.difficulty`)."""
    all_targets = [local_targets(e.path, target_spacing) for e in episodes]
    padded = pad_targets(all_targets)

    def as_tensor(values, dtype=torch.float32):
        return torch.as_tensor(np.asarray(values), dtype=dtype, device=device)

    return ScenarioPool(
        grids=grids,
        map_index=as_tensor([e.map_id for e in episodes], torch.long),
        start=as_tensor([e.start for e in episodes]),
        goal=as_tensor([e.goal for e in episodes]),
        targets=as_tensor(padded),
        num_targets=as_tensor([len(t) for t in all_targets], torch.long),
        path_length=as_tensor(
            [np.linalg.norm(np.diff(e.path, axis=0), axis=1).sum() for e in episodes]
        ),
        paths=[e.path for e in episodes],
        **_walkways(episodes, device),
        scenario=list(kinds),
        **_difficulty(grids, episodes, robot, device),
    )


def _difficulty(grids: GridStack, episodes: list[Episode], robot, device) -> dict[str, Tensor]:
    """Each episode's ``narrowest``, ``sharp_turns`` and ``difficulty``."""
    limit = difficulty.steady_turn_limit(robot)
    distance = grids.distance.cpu().numpy()
    res, origin = grids.resolution, grids.origin
    width = [difficulty.narrowest(e.path, distance[e.map_id], res, origin) for e in episodes]
    turns = [difficulty.sharp_turns(e.path, limit) for e in episodes]
    return {
        "narrowest": torch.as_tensor(width, dtype=torch.float32, device=device),
        "sharp_turns": torch.as_tensor(turns, dtype=torch.long, device=device),
        "difficulty": torch.as_tensor([difficulty.level(t) for t in turns], device=device),
    }


def _walkways(episodes: list[Episode], device) -> dict[str, Tensor]:
    """The pool's ``walkways`` ``(E, W, 2, 2)`` and ``num_walkways`` ``(E,)``."""
    ways = [np.zeros((0, 2, 2)) if e.walkways is None else e.walkways for e in episodes]
    most = max(len(w) for w in ways)
    padded = np.zeros((len(ways), most, 2, 2))
    for i, w in enumerate(ways):  # once per pool episode, at build
        if len(w):
            padded[i] = np.concatenate((w, np.repeat(w[:1], most - len(w), axis=0)))
    return {
        "walkways": torch.as_tensor(padded, dtype=torch.float32, device=device),
        "num_walkways": torch.as_tensor([len(w) for w in ways], dtype=torch.long, device=device),
    }
