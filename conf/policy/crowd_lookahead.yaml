# The lookahead that sees people (gdrl.baselines.CrowdLookaheadPolicy): each person within the
# LiDAR's range and line of sight walks on at their velocity over the horizon, and a rollout that
# brings a body within `margin` of one is priced out (the closest the dearest), so that it waits
# when nothing else keeps clear. Needs env.pedestrians.count > 0; stops with env/actions=stop.
name: crowd_lookahead
build:
  _target_: gdrl.baselines.CrowdLookaheadPolicy.for_env
  _partial_: true          # called with the env
  horizon: 4               # [steps] as the lookahead
  hitch_weight: 0.5        # [m/rad] as the lookahead
  margin: 0.3              # [m] clearance kept from every predicted person, by every body
