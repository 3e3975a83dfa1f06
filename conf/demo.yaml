# `make demo`: a scripted policy drives a few worlds through the same evaluation as an agent and
# writes a Fig. 6 style picture (robot yellow, follower red, obstacles gray, inflated zones
# dotted, local targets green stars), eval.json and demo.json into its run directory.
defaults:
  - env: guide_dog
  - reward: paper
  - hydra: default
  - _self_

task_name: demo
seed: 0
episodes: 4          # [count] worlds drawn and plotted
max_steps: 300       # [steps] per episode
policy: pursuit      # pursuit: steer towards the current local target
env:
  pool_size: 16
  lidar:
    compile: false   # a few short rollouts: compiling would take longer than they do
