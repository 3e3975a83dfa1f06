# The default: the same D3QN (double DQN, Huber, delayed target) with settings that learn within
# about 10 minutes of CPU; see the README for why each differs from Table 3.
defaults:
  - d3qn_paper
  - _self_
name: d3qn_fast
total_frames: 600000
frames_per_batch: 1024
init_random_frames: 10000
buffer_size: 200000
batch_size: 256
num_updates: 8
lr: 5.0e-4
exploration:
  eps_init: 1.0
  eps_end: 0.05
  annealing_frames: 150000
target_update:
  kind: soft
  tau: 0.01
