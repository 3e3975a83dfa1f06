"""A velocity-obstacle policy for the guide pair: generalised velocity obstacles (Wilkie, van den
Berg and Manocha, IROS 2009) along the lattice planner's path, with ORCA's reciprocity (van den
Berg et al., ISRR 2009).

A velocity obstacle is the set of commands that bring a body into a moving obstacle within a
time horizon, the obstacle keeping its velocity. The pair is no disc that can take any
velocity: its robot turns at a rate and the follower swings inside every turn on the cane. So,
as generalised velocity obstacles do for car-like robots, the obstacle is found by simulation:
the next ``horizon`` steps of the pair's plan are rolled out with the env's own model of robot,
cane and follower, and each person it sees (:class:`~gdrl.baselines.CrowdLookaheadPolicy`'s
line of sight) walks on at their velocity.

Reciprocity: ORCA shares the avoiding between agents. The people here avoid the pair
(``env.pedestrians.model=orca``, as people do), so the pair answers for its own motion only: the
plan is in the obstacle where, at some step, a body comes within ``margin`` of a predicted
person *and* closer than it would be had the pair stood where it is. Standing still is never in
it, and a person walking up to a standing pair is theirs to avoid.

The pair yields along its path, by speed alone. It drives the plan of
:class:`~gdrl.baselines.LatticePolicy` (the map, the pair's exact model); where the plan's next
steps are in the obstacle, it brakes (SLOWER, to a standstill: it needs ``env/actions=stop``)
and waits, its plan held, until they are not, then re-plans from where it stands. It does not
swerve round people: measured, a pair free to take any command outside the obstacle turned away
from people who were already turning away from it and stood across a 2 m corridor, where no one
could pass it (97% of ``corridor_passing`` episodes timed out). After ``patience`` seconds of
waiting it keeps ``squeeze_margin`` only, and goes on past people standing in its way.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torch import Tensor

from gdrl.baselines.crowd_lookahead import CrowdLookaheadPolicy
from gdrl.baselines.lattice_policy import LatticePolicy
from gdrl.baselines.model import model_state, model_step
from gdrl.safety.people import nearest_gaps

__all__ = ["VelocityObstaclePolicy"]


class VelocityObstaclePolicy:
    """Generalised velocity obstacles along the lattice plan, the pair answering for its own
    motion only (module docstring). ``yielded`` ``(B,)``: the worlds that braked for people at
    the last decision.

    Args:
        env: the :class:`~gdrl.envs.guide_dog.GuideDogEnv` it drives (people, a standstill).
        horizon: [steps] of the plan rolled out: the obstacle's time horizon over ``env.dt``.
        margin: [m] the clearance from every body to a predicted person the plan keeps, where
            standing still would.
        patience: [s] of waiting without a break, after which ``squeeze_margin`` [m] will do.
        **planner: :class:`~gdrl.baselines.LatticePolicy` settings (``replan_tolerance``, the
            lattice's).
    """

    config = "velocity_obstacle"
    knows = (
        "the map, the goal, the exact robot-cane-follower model (a global plan), and the "
        "positions, velocities and radii of the people within the LiDAR's range and line of sight"
    )

    def __init__(
        self, env, *, horizon: int = 6, margin: float = 0.3, patience: float = 5.0,
        squeeze_margin: float = 0.05, **planner,
    ) -> None:  # fmt: skip
        if env.crowd is None:
            raise ValueError(f"policy={self.config} needs people: env.pedestrians.count > 0")
        self.eyes = CrowdLookaheadPolicy(env, horizon=2, margin=margin)  # who it sees
        if not bool((env.target_speeds == 0).any()):
            raise ValueError(
                "policy=velocity_obstacle yields by braking to a standstill: it needs a target "
                "speed of 0 (env/actions=stop)"
            )
        settings = {"horizon": horizon - 1, "patience": patience, "squeeze_margin": squeeze_margin}
        for name, value in settings.items():
            if not value >= 0:
                raise ValueError(f"policy.{name} must be >= {int(name == 'horizon')}, got {value}")
        self.env, self.horizon, self.margin = env, horizon, margin
        self.patience, self.squeeze_margin = patience, squeeze_margin
        self.path = LatticePolicy(env, **planner)
        self._brake = env.action_set.names.index("SLOWER")
        self._waited = None  # (B,) [s] each world has waited for people without a break
        self._episode = None  # (B,) the pool episode of each world at the last decision
        self.yielded = None

    @classmethod
    def for_env(cls, env, **kwargs) -> VelocityObstaclePolicy:
        return cls(env, **kwargs)

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        episode = td["episode_index"][:, 0]
        if self._waited is None or self._waited.shape != episode.shape:
            self._waited = torch.zeros(episode.shape, device=td.device)
            self.yielded = torch.zeros(episode.shape, dtype=torch.bool, device=td.device)
            self._episode = episode
        waiting = self.yielded & (episode == self._episode)  # not a world's new episode
        self._episode = episode
        self._waited = torch.where(waiting, self._waited, 0.0)
        # a world that waited checks its held plan first: still in the obstacle, it waits on
        held = self._plan_ahead(waiting, advanced=False)
        still_in = waiting & (self._intrusion(td, held) > 0)
        td = self.path.act(td, hold=still_in)
        ahead = self._plan_ahead(still_in, advanced=True, chosen=td["action"])
        self.yielded = still_in | (self._intrusion(td, ahead) > 0)
        td.set("action", torch.where(self.yielded, self._brake, td["action"]))
        self._waited = torch.where(self.yielded, self._waited + self.env.dt, 0.0)
        return td

    def stats(self) -> dict[str, float]:
        return self.path.stats()

    def _plan_ahead(self, held: Tensor, *, advanced: bool, chosen: Tensor | None = None) -> Tensor:
        """``(B, horizon)``: each world's next plan actions (from the one just taken where the
        plan ``advanced``, except in the worlds ``held``); past a plan's end, or without one,
        the ``chosen`` action (IDLE before one is chosen) held."""
        back = (~held).long() if advanced else torch.zeros_like(held, dtype=torch.long)
        actions, real = self.path.upcoming(self.horizon, back)
        fill = chosen if chosen is not None else actions[:, 0].clamp_min(1)
        return torch.where(real, actions, fill.view(-1, 1))

    def _intrusion(self, td: TensorDictBase, actions: Tensor) -> Tensor:
        """``(B,)`` [m]: how much deeper than standing still the pair's rollout under
        ``actions`` ``(B, H)`` comes into the margin of a person it sees, walking on."""
        env = self.env
        centres, velocity, radii = self.eyes._visible(td)
        current = model_state(td, env)
        still, episode = current["state"], td["episode_index"][:, 0]
        impatient = self._waited >= self.patience
        margin = torch.where(impatient, self.squeeze_margin, self.margin).unsqueeze(-1)
        deepest = torch.zeros(still.shape[0], device=still.device)
        for step in range(actions.shape[1]):  # a few model steps for all worlds at once
            current, _, _ = model_step(env, current, actions[:, step], episode, margins=False)
            ahead = centres + velocity * (env.dt * (step + 1))
            moving = nearest_gaps(env.pair, current["state"], ahead, radii)
            standing = nearest_gaps(env.pair, still, ahead, radii)
            deepest = deepest.maximum((standing.minimum(margin) - moving).clamp_min(0).amax(-1))
        return deepest
