"""Furniture in a plan's rooms: desks and tables in rooms, columns in halls.

Desks are 0.7 x 1.4 m, either way round; tables square, 0.8-1.2 m a side; columns 0.4 m square,
on a grid 4 m apart, at least 1.5 m from a hall's walls. A piece goes where its cells are room
cells of its room (it may stand against a wall), off the free zones in front of doors, and a
cell clear of other pieces; a draw that does not fit is dropped (ten tries a piece). A column
is left out where it would stand in front of a door.
"""

from __future__ import annotations

import numpy as np

__all__ = ["furnish"]

_DESK = (0.7, 1.4)  # [m]
_TABLE = (0.8, 1.2)  # [m] side, drawn
_COLUMN = 0.4  # [m]
_COLUMN_SPACING = 4.0  # [m]
_COLUMN_FROM_WALL = 1.5  # [m]


def furnish(rng, plan, cells, cfg) -> np.ndarray:
    """``(nv, nu)`` bool: the cells furniture occupies in ``plan``."""
    taken = np.zeros_like(plan.keep_free)
    for k, box in enumerate(plan.rooms, start=1):  # tens of rooms per building, at build time
        if k in plan.halls:
            _columns(box, cells, taken, plan.keep_free)
            continue
        for _ in range(int(rng.integers(cfg.furniture[0], cfg.furniture[1] + 1))):
            size = _DESK if rng.random() < 0.5 else (rng.uniform(*_TABLE),) * 2
            su, sv = (cells.of(s) for s in (size[::-1] if rng.random() < 0.5 else size))
            for _try in range(10):
                u0 = int(rng.integers(box[0], max(box[0] + 1, box[1] - su + 1)))
                v0 = int(rng.integers(box[2], max(box[2] + 1, box[3] - sv + 1)))
                if _fits(plan, taken, k, u0, v0, su, sv):
                    taken[v0 : v0 + sv, u0 : u0 + su] = True
                    break
    return taken


def _fits(plan, taken, room: int, u0: int, v0: int, su: int, sv: int) -> bool:
    """Whether a piece at ``(u0, v0)`` of ``su`` x ``sv`` cells fits (module docstring)."""
    around = (slice(max(0, v0 - 1), v0 + sv + 1), slice(max(0, u0 - 1), u0 + su + 1))
    piece = (slice(v0, v0 + sv), slice(u0, u0 + su))
    inside = plan.label[piece] == room
    return bool(
        inside.all()
        and inside.shape == (sv, su)
        and not plan.keep_free[piece].any()
        and not taken[around].any()
    )


def _columns(box, cells, taken, keep_free) -> None:
    """Columns on a grid in a hall, away from its walls."""
    u0, u1, v0, v1 = box
    side, gap, edge = cells.of(_COLUMN), cells.of(_COLUMN_SPACING), cells.of(_COLUMN_FROM_WALL)
    for v in range(v0 + edge, v1 - edge - side + 1, gap):  # a few columns a hall
        for u in range(u0 + edge, u1 - edge - side + 1, gap):
            if not keep_free[v : v + side, u : u + side].any():
                taken[v : v + side, u : u + side] = True
