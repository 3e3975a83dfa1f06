"""Classical baselines: batched policies that read the env's tensordict and write ``action``,
usable wherever a TorchRL policy is (``env.rollout``, :func:`gdrl.evaluation.run_episodes`,
``python -m gdrl.evaluate policy=NAME``).

Each documents what it knows that a learned agent does not (``knows``). A policy config
(``conf/policy/*.yaml``) names a factory that takes the env: ``policy.build._target_``.
"""

from __future__ import annotations

from gdrl.baselines.crowd_lookahead import CrowdLookaheadPolicy
from gdrl.baselines.lattice import LatticePlanner, Plan
from gdrl.baselines.lattice_policy import LatticePolicy
from gdrl.baselines.lookahead import LookaheadPolicy
from gdrl.baselines.pursuit import PursuitPolicy
from gdrl.baselines.velocity_obstacle import VelocityObstaclePolicy

__all__ = [
    "CrowdLookaheadPolicy",
    "LatticePlanner",
    "LatticePolicy",
    "LookaheadPolicy",
    "Plan",
    "PursuitPolicy",
    "VelocityObstaclePolicy",
]
