# @package _global_
# The corridor reference agent: the paper's robot+follower reward, trained and evaluated on
# held-out corridors (1.8-2.6 m wide, 90 degree turns), with a longer budget than make train.
#   python -m gdrl.train experiment=corridor
#   python -m gdrl.train -m experiment=corridor seed=0,1,2
# README "Results" has its numbers against the baselines; docs/tuning.md how it was chosen.
env:
  scenario: corridor
algo:
  total_frames: 1000000      # [frames] 400k (the ablation's budget) learns less
