"""A building's plan in whole cells: a main corridor, branches off it, blocks of rooms between
them, and the doors that join rooms to corridors and to each other.

The plan is drawn in its own frame, ``u`` along the main corridor and ``v`` across it, as a label
array ``(nv, nu)``: ``-1`` wall or solid, ``0`` corridor, ``k >= 1`` room ``k``. Working in cells
keeps every wall exactly ``wall`` thick and every door exactly its width in whole cells (rounded
up, so a door is never narrower than drawn); metre boxes on a grid leave a cell in or out where
a box's edge falls on a cell centre.

* The main corridor runs the building's length, its ends dead ends at the outer wall.
* Each branch leaves it up, down or both ways (a T or an X junction); with ``dead_end`` it stops
  short of the outer wall, and the space beyond it is solid (a stair or service core).
* Each block between corridors is one open hall (``hall``) or a grid of rooms, in as many rows
  and columns as fit rooms ``room_size`` a side; a room of an inner row is reached through
  its neighbours.
* Doors: a room next to a corridor opens onto it with ``corridor_door``; rooms are then joined
  through doors between neighbours until every room that can be reached is, and neighbours side
  by side share a door with ``connecting_door`` more. A door keeps a cell of wall at either end.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from gdrl.world.buildings.config import FloorplanConfig
from gdrl.world.buildings.doors import place_doors

__all__ = ["Plan", "draw_plan"]

Box = tuple[int, int, int, int]  # (u0, u1, v0, v1) cells, half-open


@dataclass
class Plan:
    """A building in its own frame (module docstring); ``keep_free`` marks the cells in front of
    doors that furniture leaves free, ``halls`` the rooms that are open halls."""

    label: np.ndarray  # (nv, nu) int
    rooms: list[Box]  # room k is rooms[k - 1]
    halls: set[int]
    doors: list[Box]
    keep_free: np.ndarray  # (nv, nu) bool


class _Cells:
    """Metres to whole cells at ``resolution``."""

    def __init__(self, resolution: float, cfg: FloorplanConfig) -> None:
        self.res = resolution
        self.wall = max(1, round(cfg.wall / resolution))
        self.room_min = max(1, round(cfg.room_size[0] / resolution))
        self.room_max = max(self.room_min, round(cfg.room_size[1] / resolution))
        self.clearance = round(cfg.door_clearance / resolution)

    def of(self, metres: float) -> int:
        return max(1, round(metres / self.res))

    def up(self, metres: float) -> int:
        return max(1, int(np.ceil(metres / self.res - 1e-9)))


def draw_plan(rng: np.random.Generator, nu: int, nv: int, resolution: float, cfg) -> Plan:
    """A plan of ``nu`` x ``nv`` cells (module docstring)."""
    cells = _Cells(resolution, cfg)
    label = np.full((nv, nu), -1, dtype=np.int32)
    main, branches = _corridors(rng, nu, nv, cells, cfg)
    for u0, u1, v0, v1 in [main, *(b for b, _ in branches)]:
        label[v0:v1, u0:u1] = 0
    rooms, halls = [], set()
    for block in _blocks(nu, nv, main, branches, cells):
        for room, hall in _rooms(rng, block, cells, cfg):
            rooms.append(room)
            u0, u1, v0, v1 = room
            label[v0:v1, u0:u1] = len(rooms)
            if hall:
                halls.add(len(rooms))
    keep_free = np.zeros_like(label, dtype=bool)
    doors = place_doors(rng, label, rooms, cells, cfg, keep_free)
    return Plan(label, rooms, halls, doors, keep_free)


def _corridors(rng, nu: int, nv: int, cells: _Cells, cfg: FloorplanConfig):
    """The main corridor's box and the branches' ``(box, side)`` (``side`` +1 up, -1 down)."""
    wall, room = cells.wall, cells.room_min
    width = cells.of(rng.uniform(*cfg.corridor_width))
    low, high = 2 * wall + room, nv - 2 * wall - room - width
    if high < low:
        raise ValueError(
            f"env.floorplan: a {nv * cells.res:.1f} m deep building has no room for "
            f"{cfg.room_size[0]} m rooms on both sides of its corridor"
        )
    v0 = int(rng.integers(low, high + 1))
    main = (wall, nu - wall, v0, v0 + width)
    placed: list[tuple[int, int]] = []  # (u0, u1) of each branch
    count = int(rng.integers(cfg.branches[0], cfg.branches[1] + 1))
    for _ in range(20 * count):  # a few draws per branch, once per building
        if len(placed) == count:
            break
        bw = cells.of(rng.uniform(*cfg.corridor_width))
        # the high end is exclusive: a branch never starts at the last cell the check allows
        u0 = int(rng.integers(2 * wall + room, max(2 * wall + room + 1, nu - 2 * wall - room - bw)))
        spans = sorted([*placed, (u0, u0 + bw)])
        edges = [0, *(e for s in spans for e in s), nu]
        gaps = np.diff(edges)[::2]  # the blocks' widths, walls included
        if u0 + bw <= nu - 2 * wall - room and np.all(gaps >= room + 2 * wall):
            placed = spans
    branches = []
    for u0, u1 in placed:
        sides = {0: (1,), 1: (-1,), 2: (1, -1)}[int(rng.integers(3))]
        for side in sides:
            branches.append(((u0, u1, *_branch_span(rng, side, main, nv, cells, cfg)), side))
    return main, branches


def _branch_span(rng, side: int, main: Box, nv: int, cells: _Cells, cfg) -> tuple[int, int]:
    """``(v0, v1)`` of a branch leaving the main corridor on ``side``, to the outer wall or,
    with ``dead_end``, stopping at least a room short of it."""
    wall, room = cells.wall, cells.room_min
    if side > 0:
        start, end = main[3], nv - wall
        if rng.random() < cfg.dead_end and end - start >= 2 * room:
            end = int(rng.integers(start + room, end - room + 1))
        return start, end
    start, end = wall, main[2]
    if rng.random() < cfg.dead_end and end - start >= 2 * room:
        start = int(rng.integers(start + room, end - room + 1))
    return start, end


def _blocks(nu: int, nv: int, main: Box, branches, cells: _Cells) -> list[Box]:
    """The boxes between corridors and outer walls, a wall thick from each, on both sides."""
    wall, blocks = cells.wall, []
    for side, (v0, v1) in ((1, (main[3] + wall, nv - wall)), (-1, (wall, main[2] - wall))):
        spans = sorted((b[0], b[1]) for b, s in branches if s == side)
        edges = [(0, 0), *spans, (nu, nu)]
        for (_, left), (right, _) in itertools.pairwise(edges):
            u0, u1 = (left + wall if left else wall), right - wall
            if u1 > u0 and v1 > v0:
                blocks.append((u0, u1, v0, v1))
    return blocks


def _split(rng, length: int, low: int, high: int, wall: int) -> list[tuple[int, int]]:
    """``length`` cells cut into pieces of ``low``-``high`` cells where it can be, ``wall``
    cells between them: ``(start, end)`` offsets."""
    most = max(1, (length + wall) // (low + wall))
    least = min(most, max(1, -(-(length + wall) // (high + wall))))
    n = int(rng.integers(least, most + 1))
    free = length - (n - 1) * wall
    sizes = np.full(n, free // n)
    sizes[: free - int(sizes.sum())] += 1
    for i in range(n - 1):  # a few pieces: neighbours trade cells, each staying >= low
        spare = max(0, min(sizes[i], sizes[i + 1]) - low)
        give = int(rng.integers(-spare, spare + 1)) // 2 if spare else 0
        sizes[i], sizes[i + 1] = sizes[i] + give, sizes[i + 1] - give
    starts = np.concatenate(([0], np.cumsum(sizes[:-1] + wall)))
    return [(int(s), int(s + z)) for s, z in zip(starts, sizes, strict=True)]


def _rooms(rng, block: Box, cells: _Cells, cfg: FloorplanConfig):
    """The rooms of a block: one hall, or rows and columns of rooms; ``(box, is_hall)``."""
    u0, u1, v0, v1 = block
    area = (u1 - u0) * (v1 - v0) * cells.res**2
    if rng.random() < cfg.hall and area >= 25.0:
        return [(block, True)]
    wall, low, high = cells.wall, cells.room_min, cells.room_max
    rows = _split(rng, v1 - v0, low, high, wall)
    cols = _split(rng, u1 - u0, low, high, wall)
    return [((u0 + a, u0 + b, v0 + c, v0 + d), False) for (c, d) in rows for (a, b) in cols]
