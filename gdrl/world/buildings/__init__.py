"""Buildings: procedural floor plans of rooms off corridors, with doors and furniture.

``scenario=floorplan`` draws one building per map (:func:`floorplan_map`) and an episode from a
room to another through it (:func:`building_episode`); ``env.floorplan`` holds its keys
(:class:`FloorplanConfig`, each with its unit and the source of its range).

* :mod:`.layout` -- the plan in whole cells: a main corridor, branches (T and X junctions, dead
  ends), blocks of rooms or open halls between them;
* :mod:`.doors` -- where doors can go and which a building gets, every reachable room joined;
* :mod:`.furniture` -- desks and tables in rooms, columns in halls, doors kept clear;
* :mod:`.floorplan` -- the plan turned, mirrored and placed on the map; the episodes.
"""

from gdrl.world.buildings.config import FloorplanConfig
from gdrl.world.buildings.floorplan import Building, building_episode, floorplan_map

__all__ = ["Building", "FloorplanConfig", "building_episode", "floorplan_map"]
