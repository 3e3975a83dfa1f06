"""A velocity-obstacle policy for the guide pair: generalised velocity obstacles (Wilkie, van den
Berg and Manocha, IROS 2009) with ORCA's reciprocity (van den Berg et al., ISRR 2009).

A velocity obstacle is the set of commands that bring a body into a moving obstacle within a
time horizon, the obstacle keeping its velocity. The pair is no disc that can take any
velocity: its robot turns at a rate and the follower swings inside every turn on the cane. So,
as generalised velocity obstacles do for car-like robots, the obstacle is found by simulation:
each candidate command sequence (:class:`~gdrl.baselines.LookaheadPolicy`'s, over ``horizon``
steps) is rolled out with the env's own model of robot, cane and follower, and each person it
sees (:class:`~gdrl.baselines.CrowdLookaheadPolicy`'s line of sight) walks on at their velocity.

Reciprocity: ORCA shares the avoiding between agents. The people here avoid the pair
(``env.pedestrians.model=orca``, as people do), so the pair takes responsibility for its own
motion only: a rollout is in the obstacle where, at some step, a body comes within ``margin``
of a predicted person *and* closer than it would be had the pair stood where it is. Standing
still is never in it, and a person walking up to a standing pair is theirs to avoid; the pair
neither dodges people who are already dodging it (which :class:`CrowdLookaheadPolicy` does)
nor waits for a gap that a person's own avoiding would open. Among rollouts outside the
obstacle the cost-to-go decides, as in the lookahead; where every rollout is in it (a moving
pair that cannot stop short), the one that intrudes least wins.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torch import Tensor

from gdrl.baselines.crowd_lookahead import CrowdLookaheadPolicy
from gdrl.baselines.model import model_state
from gdrl.safety.people import body_gaps

__all__ = ["VelocityObstaclePolicy"]

_IN_OBSTACLE = 1e3  # the price of a rollout inside the velocity obstacle
_PER_METRE = 1e2  # and its price per metre it intrudes beyond where standing still would be


class VelocityObstaclePolicy(CrowdLookaheadPolicy):
    """Generalised velocity obstacles for the pair, the pair answering for its own motion only
    (module docstring).

    Args:
        env, hitch_weight: as :class:`~gdrl.baselines.LookaheadPolicy`.
        horizon: [steps] of each rollout: the velocity obstacle's time horizon over ``env.dt``.
        margin: [m] the clearance from every body to a predicted person that a rollout keeps,
            where standing still would.
    """

    config = "velocity_obstacle"
    knows = (
        "the map, the goal, the exact robot-cane-follower model, and the positions, velocities "
        "and radii of the people within the LiDAR's range and line of sight"
    )

    def __init__(self, env, *, horizon: int = 6, margin: float = 0.3, **kwargs) -> None:
        super().__init__(env, horizon=horizon, margin=margin, **kwargs)
        self._still = None  # (B, 4) the pair's states now, standing still

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        self._still = model_state(td, self.env)["state"]
        return super().__call__(td)

    def step_cost(self, step: int, state: Tensor, td: TensorDictBase, k: int) -> Tensor:
        centres, velocity, radii = self._seen  # tiled (B * K, ...)
        ahead = centres + velocity * (self.env.dt * (step + 1))
        moving = _nearest_body(self.env.pair, state, ahead, radii)  # (B * K, N)
        once = slice(None, None, k)  # the K rollouts of a world see the same people
        still = _nearest_body(self.env.pair, self._still, ahead[once], radii[once])
        still = still.repeat_interleave(k, dim=0)
        intrusion = (still.clamp(max=self.margin) - moving).clamp_min(0).amax(-1)
        return torch.where(intrusion > 0, _IN_OBSTACLE + _PER_METRE * intrusion, 0.0)


def _nearest_body(pair, state: Tensor, centres: Tensor, radii: Tensor) -> Tensor:
    """``(B, N)``: the gap from each person to the nearest body of the pair in ``state``."""
    return torch.stack(list(body_gaps(pair, state, centres, radii).values())).amin(0)
