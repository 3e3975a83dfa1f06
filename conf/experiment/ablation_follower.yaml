# @package _global_
# The paper's comparison: robot-only vs robot+follower agents, same everything else, over seeds,
# trained and evaluated in the corridor scenario (where the paper saw the difference).
#   python -m gdrl.train -m experiment=ablation_follower
#   python -m gdrl.train -m experiment=ablation_follower hydra/launcher=joblib   # parallel here
# Fewer seeds (the inner quotes keep Hydra from sweeping its own config):
#   python -m gdrl.train -m experiment=ablation_follower "hydra.sweeper.params.seed='range(3)'"
env:
  scenario: corridor
hydra:
  sweeper:
    params:
      reward: robot_only,paper
      seed: range(10)        # the paper averages ten runs
