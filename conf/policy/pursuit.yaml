# The scripted pursuit (gdrl.baselines.PursuitPolicy): turns towards the current local target
# while the heading error exceeds the deadband, otherwise speeds up. It ignores obstacles and
# the follower.
name: pursuit
build:
  _target_: gdrl.baselines.PursuitPolicy.for_env
  _partial_: true          # called with the env
  deadband: 0.15           # [rad]
