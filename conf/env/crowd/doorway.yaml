# @package env
# People stepping out of doors into the pair's corridor (env.scenario=doorway,
# gdrl.world.passages.doorway): 3 people walk to and fro along the walkways, out of a room
# through its door across the corridor and back, at 0.5-1.4 m/s,
# 0.25-0.3 m in radius, by ORCA; a 1.8-2.5 m corridor, 0.85-1.2 m doors.
#   python -m gdrl.evaluate policy=crowd_lookahead env/crowd=doorway eval.episodes=256
scenario: doorway
pedestrians:
  count: 3
  model: orca
  layout: walkway
