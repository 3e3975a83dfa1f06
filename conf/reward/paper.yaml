# Robot + follower (the paper's proposed agent): eq. 4 with a3 > 0, plus the §3.1 heading term.
# total = sum(weights[name] * term[name]); terms are listed in gdrl/envs/rewards.py.
name: paper
weights:
  speed: 0.05               # a1 * (v - vmin) / (vmax - vmin)
  robot_collision: -1.0     # -a2
  follower_collision: -1.0  # -a3
  heading: 0.02             # cos(angle to the local target)
  target_reached: 0.1
  goal_reached: 1.0
  progress: 0.1             # metres gained / (vmax dt)
  robot_in_margin: -0.02    # robot footprint within safety_margin of an obstacle (dotted zone)
  follower_in_margin: -0.02 # follower disc within safety_margin of an obstacle
terminate_on_follower_collision: true
custom_terms: {}            # NAME: {_target_: pkg.mod.fn, _partial_: true}; weight it in weights.NAME
