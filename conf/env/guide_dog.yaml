# The robot-cane-follower world (gdrl.GuideDogEnv); every key is a GuideDogEnv keyword argument.
defaults:
  - robot: igdr
  - sensors: default
  - actions: meta
  - _self_

batch_size: [64]          # [worlds] stepped together
device: cpu               # cpu | cuda
seed: ${seed}             # torch.Generator of the env (episode draws, sensor noise)
scenario_seed: null       # seed of the set of maps (null: seed); held-out sets use another
scenario: random          # random | corridor | map
pool_size: 256            # [episodes] (maps, for random/corridor) built once; worlds draw from them
map_size: [100, 100]      # [cells] rows, cols (the paper's 100 x 100)
resolution: 0.2           # [m/cell] -> a 20 m x 20 m map
safety_margin: 0.3        # [m] obstacle inflation (the paper's dotted zones), for planning
random:
  num_obstacles: [8, 16]     # [count]
  obstacle_size: [0.6, 3.0]  # [m] rectangle sides
  min_goal_distance: 8.0     # [m] along the shortest path
corridor:
  width: [1.8, 2.6]          # [m]
  segments: [3, 5]           # [count] straight pieces with 90 degree turns
  segment_length: [4.0, 9.0] # [m]
map_file: null            # scenario=map: a ROS map_server YAML (PGM/PNG image)
start: null               # scenario=map: [x, y, yaw] [m, m, rad]; follower starts straight behind
goal: null                # scenario=map: [x, y] [m]
observation: vector       # vector | frames
frame_size: 64            # [px] frames: egocentric image side
frame_extent: 12.8        # [m] frames: side of the area the image covers
frame_stack: 4            # [frames] stacked with TorchRL's CatFrames (frames only)
dt: 0.5                   # [s] decision period
substeps: 4               # [count] RK4 steps of the follower per dt
max_steps: 300            # [steps] time limit (truncation), 150 s
target_spacing: 2.0       # [m] between local targets along the global path
target_radius: 0.5        # [m] a local target (and the goal) counts as reached within this
collide_cane: false       # also check the cane segment (as part of the follower)
