# python -m gdrl.train [overrides]: trains the D3QN agent on the guide-dog world.
defaults:
  - env: guide_dog
  - reward: paper
  - model: dueling_mlp
  - algo: d3qn_fast
  - logger: csv
  - experiment: null
  - _self_

seed: 0
device: cpu              # cpu | cuda | auto
compile: true            # torch.compile the loss: ~20 s once, then 1.3x faster updates (1.56x with fused Adam)
resume: null             # PATH of a checkpoint.pt: continue that run, counters and buffer included
progress_bar: true       # tqdm; silent anyway when stderr is not a terminal

eval:
  episodes: 64           # [episodes] of the held-out set (pool episodes 0..N-1)
  scenario_seed: 100000  # held-out maps: a seed the training pools (seed 0..) do not use
  every_frames: 250000   # [frames] between evaluations during training (0: only at the end)
  max_steps: ${oc.select:env.max_steps,300}  # [steps] per evaluation episode
  plot_episodes: 4       # trajectories drawn in trajectories.png

checkpoint:
  every_frames: 250000   # [frames] between checkpoints (0: only at the end)
  save_buffer: true      # keep the replay buffer in the checkpoint, so resume loses nothing

hydra:
  run:
    dir: outputs/train/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: outputs/multirun/train/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
