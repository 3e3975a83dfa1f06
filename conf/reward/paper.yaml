# Robot + follower (the paper's proposed agent): eq. 4 with a3 > 0, plus the §3.1 heading term.
# total = sum(weights[name] * term[name]). The weights are gdrl.envs.rewards.RewardConfig's
# defaults (speed 0.05 = a1, robot_collision -1 = -a2, follower_collision -1 = -a3, jackknife -1
# (the hitch angle past robot.max_hitch_angle), heading 0.02,
# target_reached 0.1, goal_reached 1, progress 0.1, robot/follower_in_margin -0.02 each); the
# terms are listed in gdrl/envs/rewards.py. Another weight: reward.weights.NAME=VALUE.
# A term of your own: custom_terms.NAME: {_target_: pkg.mod.fn, _partial_: true}, then weigh it.
defaults:
  - reward_schema      # gdrl.envs.rewards.RewardConfig
  - _self_

name: paper
