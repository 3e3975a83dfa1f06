"""Crowd models beyond Helbing and Molnár's social force (:mod:`gdrl.sim.crowd`), and the guide
pair's bodies as obstacles people keep clear of.

* :mod:`gdrl.sim.people.bodies`: the robot's rectangle, the cane and the follower's disc; the
  gap, normal and velocity of each at a person.
* :mod:`gdrl.sim.people.hfv`: Helbing, Farkas & Vicsek's (2000) social force with body contact
  (``env.pedestrians.model=hfv``).
* :mod:`gdrl.sim.people.powerlaw`: Karamouzas, Skinner & Guy's (2014) anticipatory
  time-to-collision law with HFV's contact forces (``env.pedestrians.model=powerlaw``).
* :mod:`gdrl.sim.people.orca`: van den Berg et al.'s (2011) optimal reciprocal collision
  avoidance (``env.pedestrians.model=orca``).
* :mod:`gdrl.sim.people.heading`: Moussaïd, Helbing & Theraulaz's (2011) way round what is
  ahead, the preferred velocity ORCA's people steer by.
* :mod:`gdrl.sim.people.walk`: the substeps they share, with moves refused that would deepen
  an overlap.
"""

from gdrl.sim.people.bodies import PairBodies, nearest
from gdrl.sim.people.heading import way_round
from gdrl.sim.people.hfv import HFVConfig, contact_force, hfv_accelerations, hfv_integrate
from gdrl.sim.people.orca import ORCAConfig, linear_program, orca_integrate, orca_lines
from gdrl.sim.people.powerlaw import (
    PowerLawConfig,
    pair_discs,
    powerlaw_accelerations,
    powerlaw_integrate,
    time_to_collision,
)
from gdrl.sim.people.walk import deepens_overlap, euler_walk

__all__ = [
    "HFVConfig",
    "ORCAConfig",
    "PairBodies",
    "PowerLawConfig",
    "contact_force",
    "deepens_overlap",
    "euler_walk",
    "hfv_accelerations",
    "hfv_integrate",
    "linear_program",
    "nearest",
    "orca_integrate",
    "orca_lines",
    "pair_discs",
    "powerlaw_accelerations",
    "powerlaw_integrate",
    "time_to_collision",
    "way_round",
]
