"""The lookahead that sees people: :class:`~gdrl.baselines.LookaheadPolicy` with each visible
person walking on at their current velocity over the horizon (a constant-velocity prediction).

A rollout that brings any body of the pair (the robot's rectangle, the cane, the follower's disc)
within ``margin`` of a predicted person is priced out, the more the closer it comes, so that when
every rollout comes too close the one that keeps the most room wins: with a standstill level
(``env/actions=stop``) that is often to stop and let the person pass.

Who it sees: the people's ground-truth positions and velocities (the env's ``pedestrian_pose``
and ``pedestrian_velocity``) and radii, for the people within the LiDAR's ``max_range`` that its
scan shows: the beam nearest a person's bearing reads at least the distance to their near rim
(less ``gdrl.safety.people.SEEN_TOLERANCE``), so a person behind a wall is not seen.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torch import Tensor

from gdrl.baselines.lookahead import LookaheadPolicy
from gdrl.safety.people import nearest_gaps, visible_people

__all__ = ["CrowdLookaheadPolicy"]

_TOO_CLOSE = 1e3  # the price of a rollout that comes within the margin of a predicted person
_PER_METRE = 1e2  # and its price per metre closer than the margin


class CrowdLookaheadPolicy(LookaheadPolicy):
    """The lookahead with constant-velocity predictions of the people it sees (module docstring).

    Args:
        env, horizon, hitch_weight: as :class:`~gdrl.baselines.LookaheadPolicy`.
        margin: [m] the clearance from every body to a predicted person that a rollout keeps.
    """

    config = "crowd_lookahead"  # its conf/policy/ name, for errors
    knows = (
        "the map, the goal, the exact robot-cane-follower model, and the positions, velocities "
        "and radii of the people within the LiDAR's range and line of sight"
    )

    def __init__(self, env, *, margin: float = 0.3, **kwargs) -> None:
        super().__init__(env, **kwargs)
        if env.crowd is None:
            raise ValueError(f"policy={self.config} needs people: env.pedestrians.count > 0")
        if not margin >= 0:
            raise ValueError(f"policy.margin must be >= 0 [m], got {margin}")
        self.margin = margin
        self._seen = None  # (centres, velocities, radii) of the current call's people, tiled

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        k = self.sequences.shape[0]
        centres, velocity, radii = self._visible(td)
        self._seen = tuple(x.repeat_interleave(k, dim=0) for x in (centres, velocity, radii))
        return super().__call__(td)

    def _visible(self, td: TensorDictBase) -> tuple[Tensor, Tensor, Tensor]:
        """The people ``(B, N, 2)`` positions and velocities and ``(B, N)`` radii, the ones the
        robot does not see moved out of reach (:func:`gdrl.safety.people.visible_people`)."""
        return visible_people(self.env, td)

    def step_cost(self, step: int, state: Tensor, td: TensorDictBase, k: int) -> Tensor:
        centres, velocity, radii = self._seen
        ahead = centres + velocity * (self.env.dt * (step + 1))  # where each walks by then
        gap = nearest_gaps(self.env.pair, state, ahead, radii).amin(-1)  # (B * K,) any body
        short = (self.margin - gap).clamp_min(0)
        return torch.where(gap < self.margin, _TOO_CLOSE + _PER_METRE * short, 0.0)
