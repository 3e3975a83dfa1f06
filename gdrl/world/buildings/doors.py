"""Doors of a plan (:mod:`.layout`): where a door can go, and which doors a building gets.

A door can go through the wall on a side of a room wherever the cells right beyond the wall
belong to one corridor or one other room for at least the door's width, a cell of wall kept at
either end (the jambs). Which doors are built is a union-find over the corridors (one node) and
the rooms: corridor doors first (``corridor_door``), then doors between rooms wherever they join
two parts not yet joined, then a corridor door for any part still cut off, then doors between
neighbours with ``connecting_door``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["DOOR", "place_doors"]

DOOR = -2  # label of a door's cells: free, neither corridor nor room


def _runs(line: np.ndarray) -> list[tuple[int, int, int]]:
    """``(value, start, end)`` of each run of equal values in ``line``."""
    if line.size == 0:
        return []
    cuts = np.flatnonzero(np.diff(line)) + 1
    starts = np.concatenate(([0], cuts))
    ends = np.concatenate((cuts, [line.size]))
    return [(int(line[s]), int(s), int(e)) for s, e in zip(starts, ends, strict=True)]


def _lines(label: np.ndarray, box, wall: int):
    """Per side of room ``box``: ``(side, cells beyond the wall, offset of the first)``."""
    u0, u1, v0, v1 = box
    nv, nu = label.shape
    if v1 + wall < nv:
        yield "up", label[v1 + wall, u0 + 1 : u1 - 1], u0 + 1
    if v0 - wall - 1 >= 0:
        yield "down", label[v0 - wall - 1, u0 + 1 : u1 - 1], u0 + 1
    if u1 + wall < nu:
        yield "right", label[v0 + 1 : v1 - 1, u1 + wall], v0 + 1
    if u0 - wall - 1 >= 0:
        yield "left", label[v0 + 1 : v1 - 1, u0 - wall - 1], v0 + 1


def candidates(label: np.ndarray, rooms, wall: int, width: int):
    """Every door place: ``(room, neighbour, side, start, end)``, neighbour 0 a corridor."""
    found = []
    for k, box in enumerate(rooms, start=1):  # tens of rooms per building, at build time
        for side, line, offset in _lines(label, box, wall):
            for value, start, end in _runs(line):
                if value < 0 or value == k:
                    continue
                if value > 0:  # a jamb on the neighbour's side too
                    start, end = start + 1, end - 1
                if end - start >= width:
                    found.append((k, value, side, offset + start, offset + end))
    return found


def _door_box(box, side: str, at: int, width: int, wall: int):
    """``(u0, u1, v0, v1)`` of a door ``width`` cells from ``at`` through ``side``'s wall."""
    u0, u1, v0, v1 = box
    return {
        "up": (at, at + width, v1, v1 + wall),
        "down": (at, at + width, v0 - wall, v0),
        "right": (u1, u1 + wall, at, at + width),
        "left": (u0 - wall, u0, at, at + width),
    }[side]


class _Joined:
    """Union-find over node 0 (the corridors) and the rooms."""

    def __init__(self, n: int) -> None:
        self.parent = list(range(n + 1))

    def find(self, a: int) -> int:
        while self.parent[a] != a:
            self.parent[a] = self.parent[self.parent[a]]
            a = self.parent[a]
        return a

    def join(self, a: int, b: int) -> bool:
        ra, rb = self.find(a), self.find(b)
        self.parent[ra] = rb
        return ra != rb


def _choose(rng, places, n_rooms: int, cfg) -> list:
    """Which of ``places`` get a door (module docstring)."""
    joined, chosen = _Joined(n_rooms), []
    order = [places[i] for i in rng.permutation(len(places))]
    onto_corridor = {}
    for place in order:
        if place[1] == 0:
            onto_corridor.setdefault(place[0], place)
    for room, place in sorted(onto_corridor.items()):
        if rng.random() < cfg.corridor_door:
            chosen.append(place)
            joined.join(room, 0)
    between = [p for p in order if p[1] > p[0]]
    for place in between:
        if joined.join(place[0], place[1]):
            chosen.append(place)
    for room, place in sorted(onto_corridor.items()):
        if joined.join(room, 0):
            chosen.append(place)
    chosen += [p for p in between if p not in chosen and rng.random() < cfg.connecting_door]
    return chosen


def place_doors(rng, label, rooms, cells, cfg, keep_free) -> list:
    """Chooses and carves the doors (``label`` set to :data:`DOOR`); marks ``keep_free`` the
    cells within ``door_clearance`` in front of each; returns the doors' boxes."""
    width = cells.up(cfg.door_width[1])  # a place must take the widest door drawn
    places = candidates(label, rooms, cells.wall, width)
    doors, c = [], cells.clearance
    nv, nu = label.shape
    for room, _, side, start, end in _choose(rng, places, len(rooms), cfg):
        w = cells.up(rng.uniform(*cfg.door_width))
        at = int(rng.integers(start, end - w + 1))
        u0, u1, v0, v1 = _door_box(rooms[room - 1], side, at, w, cells.wall)
        label[v0:v1, u0:u1] = DOOR
        keep_free[max(0, v0 - c) : min(nv, v1 + c), max(0, u0 - c) : min(nu, u1 + c)] = True
        doors.append((u0, u1, v0, v1))
    return doors
