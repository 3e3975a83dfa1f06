"""``scenario=doorway``: a straight corridor with doors into rooms on its sides, people stepping
out of the doors into it.

The pair walks the corridor from one end to the other. Each door leads into a room behind a
wall; its walkway runs from inside the room, through the door, across the corridor to half a
metre short of the far wall, so that its person steps out in front of the pair or beside it,
and goes back in. (People walking the corridor itself are ``corridor_passing``'s.) Rooms on
the same side may run into each other (one larger room with two doors).

The door's clear width is drawn from ``door_width`` and carved in whole cells, rounded up: by
default 0.85-1.2 m, from the least an accessible door needs (ISO 21542 asks 0.85 m; the ADA
Standards 404.2.3, 32 in, 0.815 m) to a wide single door. People measure their gap to the
jambs exactly (:mod:`gdrl.sim.people.walls`); ``benchmarks/passages.py`` has 99% of them reach
the far end of their walkway through such doors within 30 s (64 held-out maps, the pair
standing).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gdrl.world.passages.carving import Passage, carve, check_range

__all__ = ["DoorwayConfig", "doorway_map"]

# [m] no door this near a corridor's end: the pair starts and stops there, and a walkway's end
# must be clear of its goal (gdrl.envs.crowd: 1 m beyond a body's disc and the person's radius)
_END_CLEARANCE = 3.0
_DOOR_GAP = 1.5  # [m] least distance between two doors on the same side
_SHORT_OF_WALL = 0.5  # [m] where a walkway stops before the far wall


@dataclass
class DoorwayConfig:
    """``env.doorway``: the corridor, its doors and the rooms behind them."""

    width: tuple[float, float] = (1.8, 2.5)  # [m] the corridor's free width, drawn per map
    length: tuple[float, float] = (12.0, 16.0)  # [m] the corridor's length
    doors: tuple[int, int] = (2, 4)  # [count] doors, each on a side drawn at random
    door_width: tuple[float, float] = (0.85, 1.2)  # [m] clear width (module docstring)
    room_depth: tuple[float, float] = (2.5, 4.0)  # [m] from the wall to the room's back
    room_width: tuple[float, float] = (2.5, 4.0)  # [m] along the corridor
    wall: float = 0.2  # [m] between the corridor and a room (at least one cell is kept)

    def validate(self, prefix: str = "env.doorway") -> None:
        for name in ("width", "length", "door_width", "room_depth", "room_width"):
            check_range(getattr(self, name), f"{prefix}.{name}", 0.0)
        check_range(self.doors, f"{prefix}.doors", 0)
        if not self.wall >= 0:
            raise ValueError(f"{prefix}.wall must be >= 0 [m], got {self.wall}")


def doorway_map(rng: np.random.Generator, shape, resolution: float, cfg: DoorwayConfig) -> Passage:
    """A corridor with doors on a ``shape`` = ``(H, W)`` grid of ``resolution`` [m]."""
    along = int(rng.integers(2))  # the corridor runs along x (0) or y (1)
    size = np.array([shape[1], shape[0]]) * resolution
    size_u, size_v = size[along], size[1 - along]
    width = float(rng.uniform(*cfg.width))
    length = float(rng.uniform(*cfg.length))
    wall = max(cfg.wall, resolution)
    depth_max = cfg.room_depth[1]
    margin = 2 * resolution
    reach = width / 2 + wall + depth_max + margin
    if length + 2 * margin > size_u or 2 * reach > size_v:
        raise ValueError(
            f"env.doorway: a {list(cfg.length)} m corridor with {depth_max} m rooms does not "
            f"fit a {size[0]:.1f} x {size[1]:.1f} m map"
        )
    u0 = rng.uniform(margin, size_u - margin - length)
    v = rng.uniform(reach, size_v - reach)  # the corridor's centre line
    free = [((u0, v - width / 2), (u0 + length, v + width / 2))]
    walls, openings, walkways = [], [], []
    for u, side in _doors(rng, u0, length, cfg):
        room_width = rng.uniform(*cfg.room_width)
        depth = rng.uniform(*cfg.room_depth)
        half_door = max(rng.uniform(*cfg.door_width), resolution) / 2 + resolution / 2
        face = v + side * width / 2  # the corridor's wall on this side
        back = face + side * wall
        free.append(_span(u - room_width / 2, u + room_width / 2, back, back + side * depth))
        # the band between corridor and room is carved by neither; painted again, it keeps a
        # cell where a cell's centre would fall on both its edges
        walls.append(_span(u - room_width / 2, u + room_width / 2, face, back))
        openings.append(_span(u - half_door, u + half_door, face, back))
        inside = back + side * 0.6 * depth
        walkways.append(((u, inside), (u, face - side * (width - _SHORT_OF_WALL))))
    line = np.array([[u0, v], [u0 + length, v]])
    if rng.random() < 0.5:
        line = line[::-1].copy()
    swap = (lambda a: np.asarray(a, dtype=float)[..., ::-1]) if along else np.asarray
    grid = carve(shape, resolution, _boxes(free, swap), _boxes(walls, swap), _boxes(openings, swap))
    return Passage(grid, swap(line).astype(float), width, swap(np.array(walkways, dtype=float)))


def _doors(rng, u0: float, length: float, cfg: DoorwayConfig) -> list[tuple[float, int]]:
    """Where the doors are along the corridor and on which side (+1 or -1): ``doors`` drawn
    between the corridor's ends, a draw too near a door on its side dropped."""
    count = int(rng.integers(cfg.doors[0], cfg.doors[1] + 1))
    placed: list[tuple[float, int]] = []
    low, high = u0 + _END_CLEARANCE, u0 + length - _END_CLEARANCE
    for _ in range(20 * count):  # a few draws per door, once per map
        if len(placed) == count or high < low:
            break
        u, side = rng.uniform(low, high), (1 if rng.random() < 0.5 else -1)
        if all(abs(u - w) >= _DOOR_GAP for w, s in placed if s == side):
            placed.append((u, side))
    return placed


def _span(u_a: float, u_b: float, v_a: float, v_b: float):
    """The box between ``u_a``-``u_b`` along the corridor and ``v_a``-``v_b`` across it."""
    return ((min(u_a, u_b), min(v_a, v_b)), (max(u_a, u_b), max(v_a, v_b)))


def _boxes(spans, swap) -> np.ndarray:
    """``(M, 2, 2)`` world boxes of the corridor-frame ``spans``; lowest and highest stay so."""
    if not spans:
        return np.zeros((0, 2, 2))
    return swap(np.array(spans, dtype=float))
