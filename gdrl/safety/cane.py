"""The cane's contacts: the segment from the hitch to the follower's rim, against the map and
against people.

The env counts the cane only when ``env.collide_cane`` makes it part of the follower (for the
reward). The safety rule counts it always, so the evaluation and the gym env measure it here,
from the pair's states, with the same sample points as :class:`~gdrl.sim.robot.GuidePair` (half a
cell apart) and the same grid lookup as the bodies' checks.
"""

from __future__ import annotations

import torch
from torch import Tensor

from gdrl.sim.crowd import disc_clearance
from gdrl.sim.followers import cane_points
from gdrl.sim.grid import GridStack

__all__ = ["cane_contacts"]


def cane_contacts(
    pair,
    grids: GridStack,
    map_index: Tensor,
    state: Tensor,
    people: tuple[Tensor, Tensor] | None = None,
    follower_xy: Tensor | None = None,
) -> dict[str, Tensor]:
    """Whether the cane of ``pair`` (a :class:`~gdrl.sim.robot.GuidePair`) in pair states
    ``state`` ``(B, 4)`` on maps ``map_index`` ``(B,)`` touches an occupied cell (``obstacle``,
    True off the map) or one of the discs ``people`` = ``(centres (B, N, 2), radii (B, N))``
    (``person``, False without people), and its smallest gap to a person [m] (``person_gap``,
    negative on contact, ``inf`` without people); ``(B,)`` each. ``follower_xy`` ``(B, 2)``:
    a person who is not where the rigid cane puts them (``env.follower``), whose cane runs
    from the hitch to their rim."""
    if state.dim() != 2 or state.shape[-1] != 4:
        raise ValueError(f"state: expected pair states (B, 4), got {tuple(state.shape)}")
    cane = cane_points(pair, state, follower_xy)
    obstacle = grids.is_occupied(map_index, cane).any(dim=-1)
    gap = torch.full_like(state[:, 0], torch.inf)
    if people is not None:
        gap = disc_clearance(cane, *people)
    return {"obstacle": obstacle, "person": gap < 0, "person_gap": gap}
