"""Shields: a Q-value policy's actions filtered by the exact robot-cane-follower model.

:class:`Shield` wraps a policy that writes ``action_value`` (gdrl's D3QN actor, any TorchRL
``QValueActor``): each step it rolls the model out from the pair's state under every action
followed by every action held, masks the actions from which no continuation stays safe, and
takes the best remaining action by the policy's own values (TorchRL's ``QValueModule`` with an
``action_mask``). What it guards depends on what it knows (``knows``):

* ``pair``: the pair's own state only (speed, turn rate, hitch angle: what the robot's wheels and
  cane sensor measure); it masks the actions after which every continuation takes the hitch
  angle past ``robot.max_hitch_angle`` (a jackknife) within the horizon;
* ``map``: the map too, as the ``lookahead`` and ``lattice`` baselines know it; it also masks
  those after which every continuation touches an obstacle (robot, cane or follower);
* ``crowd``: the map and the people the robot sees, each walking on at their velocity; it also
  masks those after which every continuation brings a body of the pair within ``margin`` of a
  person, closer than the pair standing still would be (the people avoid the pair: it answers
  for its own motion, as :class:`~gdrl.baselines.VelocityObstaclePolicy` does).

Its model is the rigid cane without faults. ``pair`` and ``map`` do not see people.

A run can also train under a shield (``python -m gdrl.train shield=pair``):
:class:`ShieldedExploration` collects with the shield's actions and epsilon-greedy among the
safe ones, and the run validates and evaluates its agent under the same shield. With
``shield.punish``, the agent's own action, where the shield ruled it out and another was safe,
is also stored as a transition that ends with that reward (:func:`punishments`).
"""

from gdrl.shield.exploration import (
    ShieldedExploration,
    punishments,
    shield_label,
    shield_punish,
    shield_suffix,
    shielded,
    trained_shield,
)
from gdrl.shield.shield import SHIELD_FALLBACKS, SHIELD_KNOWLEDGE, Shield

__all__ = [
    "SHIELD_FALLBACKS",
    "SHIELD_KNOWLEDGE",
    "Shield",
    "ShieldedExploration",
    "punishments",
    "shield_label",
    "shield_punish",
    "shield_suffix",
    "shielded",
    "trained_shield",
]
