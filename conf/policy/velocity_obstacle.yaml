# Generalised velocity obstacles for the pair (gdrl.baselines.VelocityObstaclePolicy): the
# lookahead's rollouts of robot, cane and follower against each person it sees walking on at
# their velocity; a rollout that brings a body within `margin` of one, and closer than standing
# still would, is in the obstacle. People avoid the pair; the pair answers for its own motion.
# Needs env.pedestrians.count > 0; stops with env/actions=stop.
name: velocity_obstacle
build:
  _target_: gdrl.baselines.VelocityObstaclePolicy.for_env
  _partial_: true          # called with the env
  horizon: 6               # [steps] the obstacle's time horizon: 3 s at dt = 0.5 s
  hitch_weight: 0.5        # [m/rad] as the lookahead
  margin: 0.3              # [m] clearance kept from every predicted person, where standing keeps it
  patience: 5.0            # [s] braking this long for people, the pair squeezes past them
  squeeze_margin: 0.05     # [m] the clearance it then keeps
