# `make demo`: a scripted policy drives a few worlds and the run writes
# a Fig. 6 style picture (robot yellow, follower red, obstacles gray, inflated zones dotted,
# local targets green stars) into its run directory under outputs/.
defaults:
  - env: guide_dog
  - reward: paper
  - _self_

seed: 0
episodes: 4          # [count] worlds drawn and plotted
max_steps: 300       # [steps] per episode
policy: pursuit      # pursuit: steer towards the current local target
env:
  batch_size: [4]
  pool_size: 16
  lidar:
    compile: false     # a few short rollouts: compiling would take longer than they do

hydra:
  run:
    dir: outputs/demo/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: outputs/multirun/demo/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
