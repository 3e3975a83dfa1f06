# Generalised velocity obstacles along the lattice plan (gdrl.baselines.VelocityObstaclePolicy):
# the plan's next steps of robot, cane and follower rolled out against each person it sees
# walking on at their velocity; where they bring a body within `margin` of one, and closer than
# standing still would, the pair brakes and waits, then re-plans. People avoid the pair; the
# pair answers for its own motion. Needs env.pedestrians.count > 0 and env/actions=stop.
name: velocity_obstacle
build:
  _target_: gdrl.baselines.VelocityObstaclePolicy.for_env
  _partial_: true          # called with the env
  horizon: 6               # [steps] the obstacle's time horizon: 3 s at dt = 0.5 s
  margin: 0.3              # [m] clearance kept from every predicted person, where standing keeps it
  patience: 5.0            # [s] waiting this long for people, the pair squeezes past them
  squeeze_margin: 0.05     # [m] the clearance it then keeps
  replan_tolerance: 0.05   # [m, rad] as the lattice policy
