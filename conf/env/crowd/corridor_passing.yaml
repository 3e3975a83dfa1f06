# @package env
# People walking head-on and in the same direction in 1.8-2.5 m corridors: 4 people walk the
# route of each corridor (its centre line) to and fro, each in a direction of its own, at
# 0.5-1.4 m/s, 0.25-0.3 m in radius, by ORCA.
#   python -m gdrl.evaluate policy=crowd_lookahead env/crowd=corridor_passing eval.episodes=256
scenario: corridor
corridor:
  width: [1.8, 2.5]
pedestrians:
  count: 4
  model: orca
  layout: free
  routes: path
  keep_right: 0.4          # [m] right of the centre line, as people keep to one side
