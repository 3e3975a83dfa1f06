# @package _global_
# The corridor reference agent: the paper's robot+follower reward, trained and evaluated on
# held-out corridors (1.8-2.6 m wide, 90 degree turns). Over the plain default it reads the
# follower's clearance (env.observation=vector_clearance), anneals the learning rate and trains
# longer; like every run (eval.select=best) it ends with the snapshot that scored best on
# validation corridors, here 256 of them, which the held-out corridors then measure.
#   python -m gdrl.train experiment=corridor
#   python -m gdrl.train -m experiment=corridor seed=0,1,2
# README "Results" has its numbers against the baselines; docs/tuning.md how it was chosen.
variant: D3QN corridor reference  # gdrl.report and gdrl.evaluate's name for it (a reward sweep:
                                  # variant=null, as experiment=ablation_follower sets)
optimized_metric: safe_success_rate
env:
  scenario: corridor
  observation: vector_clearance
algo:
  total_frames: 800000       # [frames]
  lr_schedule: cosine
eval:
  validation_episodes: 256  # [episodes] its policies swing: 64 maps chose worse snapshots
