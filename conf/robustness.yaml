# python -m gdrl.bench.robustness checkpoint=PATH          (a trained agent)
# python -m gdrl.bench.robustness policy=NAME              (a baseline)
# Runs the contender on the frozen static suites under every follower model (env.follower)
# and perturbation level (env.perturbations) and reports safe success per cell, with its 95%
# bootstrap CI over episodes: robustness.json, robustness.md and robustness.png (a heatmap).
defaults:
  - bench
  - _self_

task_name: robustness
suites: [random-v1]        # frozen static suites (the crowd models read the rigid cane)
followers: [rigid, compliant, leash, walker]
levels:                    # env.perturbations per level; each value drawn per episode
  none: {}
  mild:
    latency: [1, 1]
    speed_gain: [0.85, 1.0]
    turn_gain: [0.85, 1.0]
    lidar_dropout: [0.05, 0.05]
    lidar_spurious: [0.01, 0.01]
    cane_bias: [-0.05, 0.05]
  strong:
    latency: [2, 2]
    speed_gain: [0.7, 1.0]
    turn_gain: [0.7, 1.0]
    lidar_dropout: [0.15, 0.15]
    lidar_spurious: [0.03, 0.03]
    cane_bias: [-0.1, 0.1]
