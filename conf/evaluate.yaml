# python -m gdrl.evaluate checkpoint=PATH [env.KEY=VALUE ...] eval.episodes=N   (an agent)
# python -m gdrl.evaluate checkpoint=PATH shield=pair|map|crowd   (an agent, shielded: gdrl.shield)
# python -m gdrl.evaluate policy=pursuit|lookahead|lattice [env.KEY=VALUE ...] [reward=...]  (a baseline)
# A checkpoint's own config rebuilds env, reward and network; env.* overrides given on the
# command line are applied on top (e.g. env.scenario=corridor, or a ROS map with env.start/goal).
# A baseline runs on the env and reward composed here.
defaults:
  - env: guide_dog         # declares the env keys, so env.* overrides are valid
  - reward: paper          # a baseline's episode ends (a checkpoint brings its own)
  - policy: null           # a baseline of conf/policy/ instead of a checkpoint
  - shield: none           # pair | map | crowd: the agent's actions filtered by the exact model
  - hydra: default
  - _self_

task_name: evaluate
checkpoint: null           # PATH of a checkpoint.pt written by gdrl.train
trust_checkpoint: false    # true: also rebuild an older checkpoint's OmegaConf and numpy containers
variant: null              # the agent's name in gdrl.report's tables; null: the one it trained as
seed: 0                    # env generator (sensor noise) of the evaluation
device: cpu                # cpu | cuda | auto
eval:
  episodes: 64             # [episodes] pool episodes 0..N-1 of the held-out set
  scenario_seed: 100000    # held-out maps (the same default as training's evaluation)
  max_steps: ${oc.select:env.max_steps,300}
  plot_episodes: 4         # trajectories drawn in trajectories.png (0: none)
  animate: []              # evaluation episodes to animate, e.g. [0,3] -> episode_0.gif, ...
  animation_format: gif    # gif | mp4 (mp4 needs ffmpeg)
  fps: 8                   # [frames/s] of the animation (one frame per decision step)

