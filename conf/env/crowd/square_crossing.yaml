# @package env
# CrowdNav's square crossing (Chen et al., ICRA 2019), with 10 people: walking from one side of
# the pair's route to the other and back, within a 10 m square round its middle, at 1 m/s,
# 0.3 m in radius, by ORCA; open space (a 20 x 20 m map without obstacles), routes of at least 8 m.
#   python -m gdrl.evaluate policy=crowd_lookahead env/crowd=square_crossing eval.episodes=256
scenario: random
random:
  num_obstacles: [0, 0]
  min_goal_distance: 8.0
pedestrians:
  count: 10
  model: orca
  layout: square
  speed: [1.0, 1.0]
  radius: [0.3, 0.3]
