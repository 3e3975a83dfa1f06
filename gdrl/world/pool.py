"""The episodes worlds draw from, as device tensors: :class:`ScenarioPool`.

:mod:`gdrl.world.scenarios` builds a pool; :meth:`ScenarioPool.take` and :func:`cat_pools`
select and join pools (what replacing infeasible draws needs), maps and all.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, fields

import numpy as np
import torch
from torch import Tensor

from gdrl.sim.grid import GridStack
from gdrl.world.planning import local_targets

__all__ = ["ScenarioPool", "cat_pools", "pad_targets"]


def pad_targets(targets: list[np.ndarray]) -> np.ndarray:
    """Episodes' local targets ``(T_e, 2)`` as one ``(E, max T_e, 2)`` array, each padded with
    its last, the goal."""
    most = max(len(t) for t in targets)
    return np.stack([np.concatenate((t, np.repeat(t[-1:], most - len(t), 0))) for t in targets])


@dataclass
class ScenarioPool:
    """The episodes worlds draw from, as device tensors (``E`` episodes, ``K`` maps, ``T`` targets).

    Attributes:
        grids: the ``K`` maps.
        map_index: ``(E,)`` map of each episode.
        start: ``(E, 3)`` robot start pose ``(x, y, yaw)`` [m, rad]; the follower starts straight behind.
        goal: ``(E, 2)`` [m].
        targets: ``(E, T, 2)`` local targets [m], padded with the goal.
        num_targets: ``(E,)`` how many of ``targets`` are real; the last real one is the goal.
        path_length: ``(E,)`` length of the global path [m] (for SPL).
        paths: the global paths, ``(P_e, 2)`` numpy arrays, for plots.
        walkways: ``(E, W, 2, 2)`` [m] the segments people of ``layout=walkway`` walk (a
            passage's; ``W`` = 0 where no episode has any), padded with the first.
        num_walkways: ``(E,)`` how many of ``walkways`` are real.
        scenario: each episode's scenario (``random``, ``floorplan``, ...), for reports.
        narrowest: ``(E,)`` [m] the clear width at the global path's narrowest point
            (:mod:`gdrl.world.difficulty`).
        sharp_turns: ``(E,)`` the global path's turns sharper than the pair's steady circle.
        difficulty: ``(E,)`` level 0 (easy), 1 or 2 (hard), from ``sharp_turns``.
    """

    grids: GridStack
    map_index: Tensor
    start: Tensor
    goal: Tensor
    targets: Tensor
    num_targets: Tensor
    path_length: Tensor
    paths: list[np.ndarray] = field(repr=False)
    walkways: Tensor | None = field(default=None, repr=False)
    num_walkways: Tensor | None = field(default=None, repr=False)
    scenario: list[str] = field(default_factory=list, repr=False)
    narrowest: Tensor | None = field(default=None, repr=False)
    sharp_turns: Tensor | None = field(default=None, repr=False)
    difficulty: Tensor | None = field(default=None, repr=False)

    @property
    def num_episodes(self) -> int:
        return self.start.shape[0]

    def with_routes(self, routes: list[np.ndarray | None], spacing: float) -> ScenarioPool:
        """The same episodes with their local targets every ``spacing`` metres along ``routes``
        (one ``(P_e, 2)`` array [m] per episode, ending at its goal; ``None``: the episode keeps
        its targets) instead of along the global path; ``paths`` and ``path_length`` (SPL's
        shortest path) stay the grid's."""
        if len(routes) != self.num_episodes:
            raise ValueError(f"with_routes: {len(routes)} routes for {self.num_episodes} episodes")
        kept, counts = self.targets.cpu().numpy().astype(np.float64), self.num_targets.tolist()
        targets = [
            kept[e, : counts[e]]
            if r is None
            else local_targets(np.asarray(r, dtype=np.float64), spacing)
            for e, r in enumerate(routes)
        ]
        device = self.start.device
        return dataclasses.replace(
            self,
            targets=torch.as_tensor(pad_targets(targets), dtype=torch.float32, device=device),
            num_targets=torch.as_tensor([len(t) for t in targets], dtype=torch.long, device=device),
        )

    def take(self, index: Tensor) -> ScenarioPool:
        """The pool of episodes ``index`` ``(n,)``, in that order, with only their maps."""
        index = torch.as_tensor(index, dtype=torch.long, device=self.start.device)
        picked = {
            f.name: getattr(self, f.name)[index]
            for f in fields(self)
            if f.name not in ("grids", *_HOST) and getattr(self, f.name) is not None
        }
        maps, picked["map_index"] = torch.unique(picked["map_index"], return_inverse=True)
        g = self.grids
        grids = GridStack(
            *(getattr(g, n)[maps] for n in _GRID_TENSORS),
            resolution=g.resolution,
            origin=g.origin,
            safety_margin=g.safety_margin,
        )
        rows = index.tolist()
        host = {n: [getattr(self, n)[i] for i in rows] for n in _HOST if getattr(self, n)}
        return ScenarioPool(grids=grids, **host, **picked)


def cat_pools(pools: list[ScenarioPool]) -> ScenarioPool:
    """One pool of the episodes of ``pools``, in order, over all their maps (which must share
    a shape, a resolution, an origin and a safety margin)."""
    first = pools[0].grids
    for pool in pools[1:]:
        g = pool.grids
        same = (g.shape, g.resolution, g.origin, g.safety_margin)
        if same != (first.shape, first.resolution, first.origin, first.safety_margin):
            raise ValueError("cat_pools: the pools' maps differ in shape, resolution or origin")
    grids = GridStack(
        *(torch.cat([getattr(p.grids, n) for p in pools]) for n in _GRID_TENSORS),
        resolution=first.resolution,
        origin=first.origin,
        safety_margin=first.safety_margin,
    )
    offsets = np.cumsum([0] + [p.grids.occupied.shape[0] for p in pools[:-1]])
    joined = {
        "map_index": torch.cat([p.map_index + int(o) for p, o in zip(pools, offsets, strict=True)])
    }
    for name in ("start", "goal", "num_targets", "path_length", "num_walkways", *_DIFFICULTY):
        if all(getattr(p, name) is not None for p in pools):
            joined[name] = torch.cat([getattr(p, name) for p in pools])
    for name in ("targets", "walkways"):  # padded to the longest, with each row's first or last
        if all(getattr(p, name) is not None for p in pools):
            joined[name] = _cat_padded([getattr(p, name) for p in pools], last=name == "targets")
    if len({bool(p.scenario) for p in pools}) > 1:
        raise ValueError("cat_pools: some pools name their episodes' scenarios and some do not")
    host = {n: [row for p in pools for row in getattr(p, n)] for n in _HOST}
    return ScenarioPool(grids=grids, **host, **joined)


_GRID_TENSORS = ("occupied", "inflated", "clearance", "distance")
_HOST = ("paths", "scenario")  # per-episode lists, on the host
_DIFFICULTY = ("narrowest", "sharp_turns", "difficulty")


def _cat_padded(parts: list[Tensor], *, last: bool) -> Tensor:
    """``(E_i, T_i, ...)`` tensors joined along dim 0, padded along dim 1 with each row's last
    (``last``) or first entry."""
    most = max(p.shape[1] for p in parts)
    padded = []
    for p in parts:
        if p.shape[1] < most and p.shape[1] > 0:
            edge = p[:, -1:] if last else p[:, :1]
            p = torch.cat((p, edge.expand(-1, most - p.shape[1], *p.shape[2:])), dim=1)
        elif p.shape[1] < most:
            p = p.new_zeros((p.shape[0], most, *p.shape[2:]))
        padded.append(p)
    return torch.cat(padded)
