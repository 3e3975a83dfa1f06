# @package _global_
# A seconds-long run for smoke tests: `python -m gdrl.train debug=tiny`. Everything runs (the
# collector, replay, updates, an evaluation and a checkpoint on the way, the final artefacts),
# eagerly: compiling would take longer than the run.
env:
  batch_size: [8]        # [worlds]
  pool_size: 8           # [episodes]
  lidar:
    compile: false
algo:
  total_frames: 1024     # [frames]
  frames_per_batch: 256  # [frames]
  init_random_frames: 256
  batch_size: 32
  num_updates: 2
eval:
  episodes: 4
  max_steps: 40          # [steps]
  every_frames: 512      # [frames]
checkpoint:
  every_frames: 512      # [frames]
progress_bar: false
compile: false
