# @package env
# People crossing a T or X junction as the pair turns (env.scenario=junction,
# gdrl.world.passages.junction): 4 people walk to and fro along the walkways through the
# crossing, at 0.5-1.4 m/s, 0.25-0.3 m in radius, by ORCA; corridors 1.8-2.5 m wide.
#   python -m gdrl.evaluate policy=crowd_lookahead env/crowd=junction eval.episodes=256
scenario: junction
pedestrians:
  count: 4
  model: orca
  layout: walkway
