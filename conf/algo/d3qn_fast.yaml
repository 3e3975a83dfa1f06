# The default: the same D3QN (double DQN, Huber, delayed target) with settings that learn within
# about 10 minutes of CPU. Why each differs from Table 3 (d3qn_paper) is in the README.
defaults:
  - d3qn_paper
  - _self_
name: d3qn_fast
total_frames: 600000         # [frames] ~6 min here
frames_per_batch: 1024       # [frames] 64 worlds x 16 steps
init_random_frames: 10240       # [frames] 10 batches of random actions
buffer_size: 200000          # [transitions] a 10k buffer holds 10 s of 64 worlds' data
batch_size: 256
num_updates: 32              # replay ratio 8 (transitions sampled per frame collected)
lr: 2.5e-4                   # 5e-4 learnt faster, then diverged after 400k frames
n_steps: 3                   # 3-step targets (MultiStep): 80% success vs 70% with 1 step
exploration:
  eps_init: 1.0              # anneal, then exploit: a constant 0.2 keeps crashing into walls
  eps_end: 0.05
  annealing_frames: 150000
target_update:
  kind: soft
  tau: 0.005                 # 0.01 was less stable
