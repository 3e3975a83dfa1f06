# @package _global_
# Domain randomisation of the person and the robot's faults: every world draws, per episode,
# one of the four follower models (env.follower.model=mixed) and its command latency, wheel
# slip, LiDAR dropouts and false echoes and cane-sensor bias from ranges that cover
# python -m gdrl.bench.robustness's strong level. Everything else is make train's.
#   python -m gdrl.train experiment=randomised
#   python -m gdrl.bench.robustness checkpoint=outputs/train/<date_time>/checkpoint.pt
env:
  follower:
    model: mixed
  perturbations:
    latency: [0, 2]
    speed_gain: [0.7, 1.0]
    turn_gain: [0.7, 1.0]
    lidar_dropout: [0.0, 0.15]
    lidar_spurious: [0.0, 0.03]
    cane_bias: [-0.1, 0.1]
