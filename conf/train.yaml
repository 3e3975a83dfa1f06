# python -m gdrl.train [overrides]: trains the D3QN agent on the guide-dog world.
defaults:
  - env: guide_dog
  - reward: paper
  - model: dueling_mlp
  - algo: d3qn_fast
  - logger: csv
  - shield: none         # pair | map | crowd: explore, validate and evaluate under gdrl.shield
  - hydra: default
  - _self_
  - experiment: null     # experiment=NAME: a whole setup (conf/experiment/)
  - debug: null          # debug=tiny: a seconds-long run; debug=timed: what benchmarks time

task_name: train
seed: 0
device: cpu              # cpu | cuda | auto
compile: true            # torch.compile the loss (a failed compile warns and runs eagerly)
resume: null             # PATH of a checkpoint.pt: continue that run, counters and buffer included
trust_checkpoint: false  # true: also rebuild an older checkpoint's OmegaConf and numpy containers
progress_bar: true       # tqdm; silent anyway when stderr is not a terminal
time_limit_min: null     # [min] of the training loop: then stop collecting and end as at
                         # algo.total_frames (select, evaluate), the lr and epsilon schedules
                         # where they are; resume trains on; null: no limit
optimized_metric: success_rate  # the eval.json summary key that main returns to sweepers
variant: null            # the run's name in gdrl.report (null: its reward, + the shield it trained
                         # under) and gdrl.evaluate's (null: "D3QN REWARD (SCENARIO-trained)")

eval:
  episodes: 64           # [episodes] of the held-out set (pool episodes 0..N-1)
  scenario_seed: 100000  # held-out maps: a seed the training pools (seed 0..) do not use
  every_frames: 250000   # [frames] between evaluations during training (0: only at the end)
  max_steps: ${oc.select:env.max_steps,300}  # [steps] per evaluation episode
  plot_episodes: 4       # trajectories drawn in trajectories.png
  select: best           # best: end with the snapshot that scored best on validation maps; last
  select_every_frames: 100000  # [frames] between validations (select=best)
  validation_seed: 200000  # validation maps: neither the training pools nor the held-out set
  validation_episodes: ${.episodes}  # [episodes] of the validation set (select=best)

checkpoint:
  every_frames: 250000   # [frames] between checkpoints (0: only at the end)
  save_buffer: true      # keep the replay buffer in the checkpoint, so resume loses nothing
