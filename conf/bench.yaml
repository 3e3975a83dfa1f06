# python -m gdrl.bench checkpoint=PATH suite=standard      (a trained agent)
# python -m gdrl.bench policy=NAME suite=standard [env.KEY=VALUE ...]  (a baseline)
# python -m gdrl.bench checkpoint=PATH suite=crowd shield=crowd   (an agent under gdrl.shield)
# Scores every suite of the set (conf/suite/): frozen episodes (gdrl/bench/suites/), each run
# in the contender's own env with the suite's world on top; writes bench.json and bench.md.
# A checkpoint brings its env and reward; a baseline runs on the env composed here (e.g.
# env/actions=stop). The board: python -m gdrl.bench.board DIR...
defaults:
  - env: guide_dog         # a baseline's env (its actions, sensors); the suites set the world
  - reward: paper          # a baseline's reward (the suites set the episode-end rules)
  - policy: null           # a baseline of conf/policy/ instead of a checkpoint
  - suite: standard        # the set of suites (conf/suite/): standard | static | crowd | buildings
  - shield: none           # pair | map | crowd (people: suite=crowd): the agent's actions filtered by the exact model
  - hydra: default
  - _self_

task_name: bench
checkpoint: null           # PATH of a checkpoint.pt written by gdrl.train
trust_checkpoint: false    # true: also rebuild an older checkpoint's OmegaConf and numpy containers
variant: null              # the agent's name on the board; null: the one it trained as
seed: 0                    # a baseline env's seed where a suite sets none (each shipped one does)
device: cpu                # cpu | cuda | auto
plot_episodes: 4           # trajectories drawn per suite (0: none)
