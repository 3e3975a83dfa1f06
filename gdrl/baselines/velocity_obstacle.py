"""A velocity-obstacle policy for the guide pair: generalised velocity obstacles (Wilkie, van den
Berg and Manocha, IROS 2009) along the pair's path, with ORCA's reciprocity (van den Berg et
al., ISRR 2009).

A velocity obstacle is the set of commands that bring a body into a moving obstacle within a
time horizon, the obstacle keeping its velocity. The pair is no disc that can take any
velocity: its robot turns at a rate and the follower swings inside every turn on the cane. So,
as generalised velocity obstacles do for car-like robots, the obstacle is found by simulation:
each candidate command sequence (:class:`~gdrl.baselines.LookaheadPolicy`'s, over ``horizon``
steps) is rolled out with the env's own model of robot, cane and follower, and each person it
sees (:class:`~gdrl.baselines.CrowdLookaheadPolicy`'s line of sight) walks on at their velocity.

Reciprocity: ORCA shares the avoiding between agents. The people here avoid the pair
(``env.pedestrians.model=orca``, as people do), so the pair answers for its own motion only: a
rollout is in the obstacle where, at some step, a body comes within ``margin`` of a predicted
person *and* closer than it would be had the pair stood where it is. Standing still is never in
it, and a person walking up to a standing pair is theirs to avoid.

The pair yields along its path, by speed alone. It takes the sequence the lookahead would take
on the static map; where that one is in the obstacle, it brakes (SLOWER, to a standstill with
``env/actions=stop``) and goes on when the way is clear. It does not swerve round people:
measured, a pair free to choose any sequence outside the obstacle turned away from people who
were already turning away from it and stood across a 2 m corridor, where no one could pass it
(97% of ``corridor_passing`` episodes timed out). Standing in line, it leaves the corridor's
sides to the people, who squeeze past where they must (:mod:`gdrl.sim.people.heading`).
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torch import Tensor

from gdrl.baselines.crowd_lookahead import CrowdLookaheadPolicy
from gdrl.baselines.model import model_state
from gdrl.safety.people import body_gaps

__all__ = ["VelocityObstaclePolicy"]


class VelocityObstaclePolicy(CrowdLookaheadPolicy):
    """Generalised velocity obstacles along the pair's path, the pair answering for its own
    motion only (module docstring). ``yielded`` ``(B,)`` says which worlds braked for people at
    the last decision.

    Args:
        env, hitch_weight: as :class:`~gdrl.baselines.LookaheadPolicy`.
        horizon: [steps] of each rollout: the velocity obstacle's time horizon over ``env.dt``.
        margin: [m] the clearance from every body to a predicted person that a rollout keeps,
            where standing still would.
        patience: [s] of braking for people without a break, after which the pair goes on
            past them at ``squeeze_margin`` [m] (people of ORCA and the pair can wait for each
            other in a narrow corridor for ever).
    """

    config = "velocity_obstacle"
    knows = (
        "the map, the goal, the exact robot-cane-follower model, and the positions, velocities "
        "and radii of the people within the LiDAR's range and line of sight"
    )

    def __init__(
        self, env, *, horizon: int = 6, margin: float = 0.3, patience: float = 5.0,
        squeeze_margin: float = 0.05, **kwargs,
    ) -> None:  # fmt: skip
        super().__init__(env, horizon=horizon, margin=margin, **kwargs)
        if not bool((env.target_speeds == 0).any()):
            raise ValueError(
                "policy=velocity_obstacle yields by braking to a standstill: it needs a target "
                "speed of 0 (env/actions=stop)"
            )
        for name, value in {"patience": patience, "squeeze_margin": squeeze_margin}.items():
            if not value >= 0:
                raise ValueError(f"policy.{name} must be >= 0, got {value}")
        self.patience, self.squeeze_margin = patience, squeeze_margin
        self._waited = None  # (B,) [s] each world has braked for people without a break
        self._episode = None  # (B,) the pool episode each world was in at the last decision
        slower = env.action_set.names.index("SLOWER")
        self._brake = int(((self.sequences == slower).all(dim=1)).nonzero()[0, 0])
        self._still = None  # (B, 4) the pair's states now, standing still
        self._intrusion = None  # (B * K,) each rollout's deepest intrusion so far
        self.yielded = None

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        self._still = model_state(td, self.env)["state"]
        self._intrusion = None
        episode = td["episode_index"][:, 0]
        if self._waited is None or self._waited.shape != episode.shape:
            self._waited, self._episode = torch.zeros(episode.shape, device=td.device), episode
        # a world in another pool episode has not waited (one drawn twice in a row: it has)
        self._waited = torch.where(episode == self._episode, self._waited, 0.0)
        self._episode = episode
        out = super().__call__(td)
        self._waited = torch.where(self.yielded, self._waited + self.env.dt, 0.0)
        return out

    def choose(self, cost: Tensor) -> Tensor:
        """The lookahead's choice on the static map (``cost``, ``(B, K)``, without people),
        replaced by braking where it is in the obstacle."""
        b, k = cost.shape
        best = cost.argmin(dim=-1)
        intrusion = self._intrusion.view(b, k).gather(1, best[:, None])[:, 0]
        self.yielded = intrusion > 0
        chosen = torch.where(self.yielded, self._brake, best)
        return torch.where(torch.arange(k, device=cost.device) == chosen[:, None], 0.0, 1.0)

    def step_cost(self, step: int, state: Tensor, td: TensorDictBase, k: int) -> Tensor | float:
        """Nothing added to the static cost; the rollouts' intrusions into the obstacle are
        kept for :meth:`choose`."""
        centres, velocity, radii = self._seen  # tiled (B * K, ...)
        ahead = centres + velocity * (self.env.dt * (step + 1))
        moving = _nearest_body(self.env.pair, state, ahead, radii)  # (B * K, N)
        once = slice(None, None, k)  # the K rollouts of a world see the same people
        still = _nearest_body(self.env.pair, self._still, ahead[once], radii[once])
        still = still.repeat_interleave(k, dim=0)
        # after waiting ``patience`` seconds, the pair squeezes past at ``squeeze_margin``
        impatient = (self._waited >= self.patience).repeat_interleave(k)
        margin = torch.where(impatient, self.squeeze_margin, self.margin).unsqueeze(-1)
        deeper = (still.minimum(margin) - moving).clamp_min(0).amax(-1)
        self._intrusion = deeper if self._intrusion is None else self._intrusion.maximum(deeper)
        return 0.0


def _nearest_body(pair, state: Tensor, centres: Tensor, radii: Tensor) -> Tensor:
    """``(B, N)``: the gap from each person to the nearest body of the pair in ``state``."""
    return torch.stack(list(body_gaps(pair, state, centres, radii).values())).amin(0)
