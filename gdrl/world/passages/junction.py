"""``scenario=junction``: two corridors crossing in a T or an X, the pair turning at the
crossing, people walking straight through it.

The pair comes up one arm and turns left or right into a second. In a T the third arm is
opposite the second (the pair comes up the T's stem and turns into its bar); an X has a fourth,
straight on. People walk the bar from the third arm through the crossing and ``_PAST_CROSSING``
into the arm the pair turns into, across the pair's turn, and back; in an X also from the
fourth arm through the crossing ``_PAST_CROSSING`` into the pair's arm, head-on with it as it
comes up. Arms end in dead ends (a closed building's corridors); the walkways stop half a metre
short of them. People turn back short of the pair's start and goal: measured, people whose
walkway ran on to 3 m short of the pair's goal gathered at their turning point, in its way,
and 77% of 256 episodes of the velocity obstacle timed out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gdrl.world.passages.carving import Passage, box, carve, check_range

__all__ = ["CROSSINGS", "JunctionConfig", "junction_map"]

CROSSINGS = ("T", "X", "any")
_DIRECTIONS = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])  # E, N, W, S
_SHORT_OF_END = 0.5  # [m] where a walkway stops before an arm's dead end
_PAST_CROSSING = 1.5  # [m] how far beyond the crossing's edge a walkway enters the pair's arms


@dataclass
class JunctionConfig:
    """``env.junction``: the crossing's corridors."""

    width: tuple[float, float] = (1.8, 2.5)  # [m] free width of both corridors, drawn per map
    arm_length: tuple[float, float] = (5.0, 8.0)  # [m] centre of the crossing to an arm's end
    crossing: str = "any"  # T, X, or any (each map draws one of the two)

    def validate(self, prefix: str = "env.junction") -> None:
        check_range(self.width, f"{prefix}.width", 0.0)
        check_range(self.arm_length, f"{prefix}.arm_length", 0.0)
        if self.crossing not in CROSSINGS:
            raise ValueError(
                f"{prefix}.crossing: unknown {self.crossing!r}; choose one of {CROSSINGS}"
            )


def junction_map(
    rng: np.random.Generator, shape, resolution: float, cfg: JunctionConfig
) -> Passage:
    """A junction on a ``shape`` = ``(H, W)`` grid of ``resolution`` [m] (module docstring)."""
    size = np.array([shape[1], shape[0]]) * resolution
    width = float(rng.uniform(*cfg.width))
    length = rng.uniform(*cfg.arm_length, size=4)
    crossing = cfg.crossing if cfg.crossing != "any" else ("T", "X")[int(rng.integers(2))]
    come = int(rng.integers(4))  # the arm the pair comes up
    turn = (come + (1 if rng.random() < 0.5 else 3)) % 4  # the arm it turns into
    arms = [come, turn, (turn + 2) % 4] + ([(come + 2) % 4] if crossing == "X" else [])
    margin = 2 * resolution  # the border cell and one to spare
    reach = np.full(4, width / 2)  # how far the corridors reach E, N, W, S of the centre
    reach[arms] = length[arms] + width / 2
    low = np.array([reach[2], reach[3]]) + margin  # west and south of the centre
    high = size - np.array([reach[0], reach[1]]) - margin
    if np.any(low > high):
        raise ValueError(
            f"env.junction: arms of {list(cfg.arm_length)} m and {list(cfg.width)} m corridors "
            f"do not fit a {size[0]:.1f} x {size[1]:.1f} m map"
        )
    centre = rng.uniform(low, high)

    def end(arm, short=0.0):
        return centre + (length[arm] - short) * _DIRECTIONS[arm]

    grid = carve(shape, resolution, np.stack([box(centre, end(a), width / 2) for a in arms]))
    line = np.stack((end(come), centre, end(turn)))

    def past_crossing(arm):
        return centre + (width / 2 + _PAST_CROSSING) * _DIRECTIONS[arm]

    walkways = [(past_crossing(turn), end(arms[2], _SHORT_OF_END))]
    if crossing == "X":
        walkways.append((past_crossing(come), end(arms[3], _SHORT_OF_END)))
    return Passage(grid, line, width, np.asarray(walkways, dtype=float))
