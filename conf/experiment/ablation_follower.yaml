# @package _global_
# The paper's comparison: robot-only vs robot+follower agents, same everything else, over seeds,
# trained and evaluated in the corridor scenario (where the paper saw the difference). Both
# variants train as the corridor reference agent does (experiment=corridor: the follower's
# clearance observed, the cosine lr schedule, 800k frames, the validated snapshot); only the
# reward differs.
#   python -m gdrl.train -m experiment=ablation_follower
#   python -m gdrl.train -m experiment=ablation_follower hydra/launcher=joblib   # parallel here
# Fewer seeds (the inner quotes keep Hydra from sweeping its own config):
#   python -m gdrl.train -m experiment=ablation_follower "hydra.sweeper.params.seed='range(3)'"
defaults:
  - corridor
  - _self_
variant: null                # not the corridor reference's name: gdrl.evaluate names each by its reward
hydra:
  sweeper:
    params:
      reward: robot_only,paper
      seed: range(10)        # the paper averages ten runs
