# @package _global_
# A run to time the training loop (benchmarks/): the default config with nothing on the way
# that is not training (no logger, no evaluation or checkpoint before the end) and a 2-episode
# final evaluation. Set algo.total_frames to the budget to time.
defaults:
  - override /logger: none

algo:
  init_random_frames: 2048
eval:
  episodes: 2
  every_frames: 0
checkpoint:
  every_frames: 0
  save_buffer: false
progress_bar: false
