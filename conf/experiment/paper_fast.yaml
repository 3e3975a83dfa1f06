# @package _global_
# The paper's observation and network (4 stacked 64 x 64 situation-assessment frames, the
# Table 2 D3QN) with settings that learn within an hour of CPU: d3qn_fast's replay ratio,
# annealed exploration and soft target (instead of Table 3's), the conv trunk in bfloat16 where
# the device has bf16 kernels, and a 55-minute budget. Each change is measured in
# docs/frames.md; the paper's own: experiment=paper.
defaults:
  - override /model: d3qn
  - override /algo: d3qn_fast
env:
  observation: frames
  frame_stack: 4
model:
  network:
    trunk_dtype: auto        # bfloat16 where the device has bf16 kernels (1.66x the float32
                             # learner on AVX-512 BF16; no worse per frame), else float32 (bf16
                             # emulated on an AVX2 CPU: 6.4x slower)
algo:
  n_steps: 1                 # 3-step targets learnt no faster per frame (docs/frames.md)
time_limit_min: 55           # [min] of the training loop, then select and evaluate
eval:
  select_every_frames: 50000  # [frames] validations for the snapshot (a run reaches ~250k)
