# @package env
# People walking between random goals on the random and corridor maps (experiment=pedestrians'
# crowd), by ORCA: 8 a world, 0.5-1.4 m/s, 0.25-0.3 m in radius.
#   python -m gdrl.evaluate policy=crowd_lookahead env/crowd=flow eval.episodes=256
pedestrians:
  count: 8
  model: orca
  layout: free
