# @package env
# CrowdNav's circle crossing (Chen et al., ICRA 2019): 5 people on a 4 m circle round the middle
# of the pair's route, each walking to the point opposite and back at 1 m/s, 0.3 m in radius,
# by ORCA; open space (a 20 x 20 m map without obstacles), routes of at least 8 m.
#   python -m gdrl.evaluate policy=crowd_lookahead env/crowd=circle_crossing eval.episodes=256
scenario: random
random:
  num_obstacles: [0, 0]
  min_goal_distance: 8.0
pedestrians:
  count: 5
  model: orca
  layout: circle
  speed: [1.0, 1.0]
  radius: [0.3, 0.3]
