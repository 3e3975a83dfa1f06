"""``env.floorplan``: the keys of a procedural building, each with its unit and where its range
comes from."""

from __future__ import annotations

from dataclasses import dataclass

from gdrl.world.passages.carving import check_range

__all__ = ["FloorplanConfig"]


@dataclass
class FloorplanConfig:
    """A building of rooms off corridors (:mod:`gdrl.world.buildings`).

    Ranges are ``[low, high]``, drawn uniformly per building (per door, room or piece where it
    says so). Sources: corridors from 1.5 m, the wheelchair turning circle of the ADA Standards
    (304.3, 60 in), to 2.5 m, past the 2.44 m (96 in) the IBC asks of hospital corridors
    (1020.2); doors from the 0.85 m clear width of ISO 21542 (ADA 404.2.3 asks 0.815 m) to a
    wide single door; rooms of 3-6 m a side, from a single office to a meeting room; desks
    (0.7 x 1.4 m), tables (0.8-1.2 m) and columns (0.4 m) of office furniture.
    """

    size: tuple[float, float] = (15.0, 40.0)  # [m] each side of the building, capped at the map
    corridor_width: tuple[float, float] = (1.5, 2.5)  # [m] clear width, per corridor
    door_width: tuple[float, float] = (0.85, 1.2)  # [m] clear width, per door, whole cells up
    room_size: tuple[float, float] = (3.0, 6.0)  # [m] a room's side
    branches: tuple[int, int] = (1, 3)  # [count] corridors off the main one (T or X junctions)
    dead_end: float = 0.5  # probability that a branch stops short of the outer wall
    hall: float = 0.15  # probability that a block of rooms is one open hall, with columns
    connecting_door: float = 0.3  # probability of a door between two rooms side by side
    corridor_door: float = 0.8  # probability that a room next to a corridor opens onto it
    furniture: tuple[int, int] = (0, 3)  # [count] desks and tables per room
    door_clearance: float = 1.2  # [m] kept free of furniture in front of a door, both sides
    wall: float = 0.2  # [m] thickness of every wall (at least one cell)
    route_length: tuple[float, float] = (20.0, 60.0)  # [m] start to goal, shortest path

    def validate(self, prefix: str = "env.floorplan") -> None:
        for name in ("size", "corridor_width", "door_width", "room_size", "route_length"):
            check_range(getattr(self, name), f"{prefix}.{name}", 0.0)
        check_range(self.branches, f"{prefix}.branches", 0)
        check_range(self.furniture, f"{prefix}.furniture", 0)
        for name in ("dead_end", "hall", "connecting_door", "corridor_door"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{prefix}.{name} is a probability in [0, 1], got {value}")
        for name in ("door_clearance", "wall"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{prefix}.{name} must be >= 0 [m], got {getattr(self, name)}")
        if self.size[0] < 2 * self.room_size[0] + self.corridor_width[1] + 4 * self.wall:
            raise ValueError(
                f"{prefix}.size: a {self.size[0]} m building has no room for {self.room_size[0]} m "
                f"rooms on both sides of a {self.corridor_width[1]} m corridor"
            )
