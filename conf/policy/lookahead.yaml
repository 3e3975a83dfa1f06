# A receding-horizon planner on the tractor-trailer model (gdrl.baselines.LookaheadPolicy): it
# knows the map, the goal and the exact model; each step it rolls out 25 two-primitive action
# sequences with the env's own dynamics, rejects those that collide or jackknife, and takes the
# first action of the one with the lowest cost-to-go.
name: lookahead
build:
  _target_: gdrl.baselines.LookaheadPolicy.for_env
  _partial_: true          # called with the env
  horizon: 4               # [steps] 2 s at dt = 0.5 s (of 4, 8 and 12, the best on held-out corridors)
  hitch_weight: 0.5        # [m/rad] cost of the final hitch angle beside the cost-to-go [m]
