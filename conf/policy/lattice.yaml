# A hybrid-A* planner over the env's motion primitives (gdrl.baselines.LatticePolicy): it knows
# the map, the goal and the exact model; it plans each episode once, from its start to its goal,
# in the pair's state (robot pose, cane heading, speed level), rejecting any primitive in which
# the robot, the follower or the cane collides or the pair jackknifes; it re-plans when the pair
# leaves its plan, and drives the lookahead where it has no plan.
name: lattice
build:
  _target_: gdrl.baselines.LatticePolicy.for_env
  _partial_: true          # called with the env
  replan_tolerance: 0.05   # [m, rad] deviation from the plan that triggers a new one
  steps_per_primitive: 2   # [steps] an action is held for 1 s at dt = 0.5 s
  cell: 0.2                # [m] key cell of the robot's position
  heading_bins: 16         # key bins of the robot's heading
  hitch_bins: 7            # key bins of the hitch angle over +-robot.max_hitch_angle
  heuristic_weight: 1.5    # weighted A*: plans cost at most 1.5 x the cheapest within the key
  margin_weight: 0.5       # [s/s] extra cost per second of a body within the safety margin
  pops: 32                 # nodes each world expands per search iteration
  max_expansions: 20000    # per world and plan; then "no plan"
  retry:                   # where that ran out of budget, search again, greedier (the
    heuristic_weight: 3.0  # feasibility oracle's settings: it finds plans for other episodes)
    max_expansions: 8000
