# @package _global_
# A learned guide among people: ORCA people walking between random points of random maps,
# corridors, junctions and doorways (the crowd suites' kinds of world, on training maps), seen as the
# nearest few in sight (env.observation=vector_pedestrians, ground truth gated by the LiDAR's
# line of sight), read by SARL's attention (model=crowd_attention), with the stop action and the
# people-aware reward (reward=crowd). Scored on the crowd suites:
#   python -m gdrl.train experiment=crowd
#   python -m gdrl.bench checkpoint=outputs/train/runs/.../checkpoint.pt suite=crowd
# The robot-only vs robot+follower ablation among people, one multirun:
#   python -m gdrl.train -m experiment=crowd reward=crowd,crowd_robot_only "hydra.sweeper.params.seed='range(3)'"
defaults:
  - override /env/actions: stop
  - override /model: crowd_attention
  - override /reward: crowd
optimized_metric: safe_success_rate
algo:
  total_frames: 300000       # [frames] validation peaked at 100k frames in a 600k run (docs/crowd.md)
env:
  observation: vector_pedestrians
  observed_pedestrians: 4
  scenario: mixed
  mixture:
    random: 2.0
    corridor: 1.0
    junction: 1.0
    doorway: 1.0
  random:
    num_obstacles: [0, 16]    # [count] open space (circle crossing) to the flow suite's 8-16
  pedestrians:
    count: 6
    model: orca
    layout: free
