"""A frozen suite: a named, versioned set of episodes, stored as data.

A suite file (``<name>.npz``) holds the episodes themselves, not a recipe for drawing them: the
maps (occupancy, bit-packed; their resolution and origin), each episode's start, goal, local
targets and global path, the walkways people walk, and the difficulty measures; and a ``meta``
JSON document with the world settings the episodes are evaluated under (the time limit, the
people), the recipe it was frozen from, and the SHA-256 of the content. So a suite does not
change when a generator does: a regenerated suite that differs is a new version, under a new
name (``random-v2``).

It is read with ``numpy.load(allow_pickle=False)``, its members' sizes are checked before they
are inflated, and every array's dtype, shape and range is checked (:mod:`gdrl.bench.checks`):
a malformed or altered file is one :class:`SuiteError` naming it.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from gdrl.sim.grid import GridStack
from gdrl.world.pool import ScenarioPool

__all__ = [
    "END_RULES",
    "FORMAT",
    "SCORING_RULES",
    "WORLD_KEYS",
    "Suite",
    "SuiteError",
    "content_hash",
    "suite_from_pool",
]

FORMAT = "gdrl-suite/1"
# the env keys a suite fixes: the episodes' world and how they are scored; the agent's own
# (observation, actions, robot, sensors, dt) stay its
WORLD_KEYS = (
    "scenario",
    "map_file",
    "resolution",
    "safety_margin",
    "target_radius",
    "max_steps",
    "pedestrians",
    "seed",
)
END_RULES = (
    "terminate_on_follower_collision",
    "terminate_on_jackknife",
    "terminate_on_pedestrian_collision",
)
# episode-end rules every suite scores with, whatever the contender trained with
SCORING_RULES = {"terminate_on_follower_pedestrian_collision": True}


class SuiteError(ValueError):
    """A suite file that is missing, malformed or altered."""


@dataclass
class Suite:
    """A frozen set of episodes: ``meta`` (name, world, recipe, hash) and the arrays."""

    meta: dict[str, Any]
    arrays: dict[str, np.ndarray]

    @property
    def name(self) -> str:
        return str(self.meta["name"])

    @property
    def num_episodes(self) -> int:
        return int(self.arrays["start"].shape[0])

    @property
    def hash(self) -> str:
        return str(self.meta["hash"])

    def occupied(self) -> np.ndarray:
        """The ``(K, H, W)`` bool maps."""
        shape = tuple(self.meta["map_shape"])
        bits = np.unpackbits(self.arrays["occupied_bits"], count=int(np.prod(shape)))
        return bits.astype(bool).reshape(shape)

    def pool(self, device: torch.device | str = "cpu") -> ScenarioPool:
        """The suite's episodes as the pool a :class:`~gdrl.envs.guide_dog.GuideDogEnv` runs."""
        grid = self.meta["grid"]  # the maps' own (a ROS map's resolution, not the env's)
        grids = GridStack.from_numpy(
            self.occupied(),
            resolution=float(grid["resolution"]),
            origin=tuple(grid["origin"]),
            safety_margin=float(grid["safety_margin"]),
            device=device,
        )
        a = self.arrays
        tensor = lambda name: torch.as_tensor(a[name], device=device)  # noqa: E731
        long = lambda name: tensor(name).long()  # noqa: E731
        offsets = a["path_offsets"]
        points = a["path_points"].astype(np.float64)
        paths = [points[offsets[i] : offsets[i + 1]] for i in range(self.num_episodes)]
        return ScenarioPool(
            grids=grids,
            map_index=long("map_index"),
            start=tensor("start"),
            goal=tensor("goal"),
            targets=tensor("targets"),
            num_targets=long("num_targets"),
            path_length=tensor("path_length"),
            paths=paths,
            walkways=tensor("walkways"),
            num_walkways=long("num_walkways"),
            scenario=[str(s) for s in a["scenario"]],
            narrowest=tensor("narrowest"),
            sharp_turns=long("sharp_turns"),
            difficulty=long("difficulty"),
        )


def suite_from_pool(pool: ScenarioPool, meta: dict[str, Any]) -> Suite:
    """A suite of every episode of ``pool``; ``meta`` gives its name, world and recipe, and
    gains the maps' shape, the origin and the content hash."""
    e = pool.num_episodes
    host = lambda t, dtype: t.detach().cpu().numpy().astype(dtype)  # noqa: E731
    nan = torch.full((e,), float("nan"))
    zeros = torch.zeros(e, dtype=torch.long)
    walkways = pool.walkways if pool.walkways is not None else torch.zeros(e, 0, 2, 2)
    paths = [np.asarray(p, dtype=np.float32).reshape(-1, 2) for p in pool.paths]
    arrays = {
        "occupied_bits": np.packbits(host(pool.grids.occupied, bool).ravel()),
        "map_index": host(pool.map_index, np.int64),
        "start": host(pool.start, np.float32),
        "goal": host(pool.goal, np.float32),
        "targets": host(pool.targets, np.float32),
        "num_targets": host(pool.num_targets, np.int64),
        "path_length": host(pool.path_length, np.float32),
        "path_points": np.concatenate(paths) if paths else np.zeros((0, 2), np.float32),
        "path_offsets": np.cumsum([0] + [len(p) for p in paths]).astype(np.int64),
        "walkways": host(walkways, np.float32),
        "num_walkways": host(_or(pool.num_walkways, zeros), np.int64),
        "scenario": np.array(pool.scenario or [str(meta["world"]["scenario"])] * e, dtype="<U32"),
        "narrowest": host(_or(pool.narrowest, nan), np.float32),
        "sharp_turns": host(_or(pool.sharp_turns, zeros), np.int64),
        "difficulty": host(_or(pool.difficulty, zeros), np.int64),
    }
    meta = {
        **meta,
        "format": FORMAT,
        "episodes": e,
        "map_shape": list(pool.grids.occupied.shape),
        "grid": {
            "resolution": float(pool.grids.resolution),
            "origin": [float(pool.grids.origin[0]), float(pool.grids.origin[1])],
            "safety_margin": float(pool.grids.safety_margin),
        },
    }
    meta["hash"] = content_hash(meta, arrays)
    return Suite(meta=meta, arrays=arrays)


def _or(value, default):
    return default if value is None else value


# what the hash covers besides the arrays: the episodes and the world they are scored in, not
# the description or the gdrl version that froze them
HASHED_META = ("format", "name", "world", "reward", "episodes", "map_shape", "grid")


def content_hash(meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> str:
    """``sha256:<hex>`` of the hashed meta keys (canonical JSON) and every array (name, dtype,
    shape, bytes), in name order."""
    digest = hashlib.sha256()
    digest.update(json.dumps({k: meta.get(k) for k in HASHED_META}, sort_keys=True).encode())
    for name in sorted(arrays):
        array = np.ascontiguousarray(arrays[name])
        digest.update(f"{name}:{array.dtype.str}:{array.shape}".encode())
        digest.update(array.tobytes())
    return f"sha256:{digest.hexdigest()}"
