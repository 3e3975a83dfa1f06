"""Passages where a guide meets people: junctions and doorways, each a map, the pair's route
through it, and the walkways its people walk to and fro (``env.pedestrians.layout=walkway``).

* ``junction`` (:mod:`.junction`): two corridors crossing in a T or an X; the pair turns from
  one arm into another while people walk straight through the crossing.
* ``doorway`` (:mod:`.doorway`): a straight corridor with doors into rooms on its sides; people
  step out of the doors into the corridor and back, and walk along it.

Each generator returns a :class:`Passage`: the occupancy grid, the pair's route (a centre
line, as :func:`gdrl.world.scenarios.corridor_map`'s, so that
:func:`gdrl.world.episodes.corridor_episode` starts the pair at one end and puts the goal at
the other), the corridor width and the walkways ``(W, 2, 2)`` [m], straight segments.
"""

from gdrl.world.passages.carving import Passage
from gdrl.world.passages.doorway import DoorwayConfig, doorway_map
from gdrl.world.passages.junction import JunctionConfig, junction_map

__all__ = ["DoorwayConfig", "JunctionConfig", "Passage", "doorway_map", "junction_map"]
