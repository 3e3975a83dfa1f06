# The recipes the shipped suites were frozen from (python -m gdrl.bench.freeze NAME). A suite
# file holds its episodes, not this recipe: a generator change cannot alter a frozen suite, and
# tests/test_bench.py fails if a recipe no longer gives its suite (then freeze a new version,
# NAME-v2, and keep the old file). Each recipe: Hydra overrides of conf/evaluate.yaml (the env
# and the episode-end rules the episodes are drawn and scored with), the number of episodes,
# the held-out scenario_seed, and the env seed (people, sensor noise) they are run at.
random-v1:
  description: random maps of the paper's Fig. 5 (20 m x 20 m, 0.2 m cells), 64 episodes
  overrides: []
  episodes: 64
corridor-v1:
  description: corridors with turns and side obstacles (Fig. 5), 64 episodes
  overrides: [env.scenario=corridor]
  episodes: 64
floorplan-v1:
  description: furnished floor plans, room to room through doors, every one planned by the lattice, 64 episodes
  overrides: [env.scenario=floorplan]
  episodes: 64
office-v1:
  description: examples/maps/floor.yaml, an office floor as a ROS map, random starts and goals the lattice planned, 64 episodes
  overrides: [env.scenario=map, env.map_file=examples/maps/floor.yaml, env.feasibility=all]
  episodes: 64
circle_crossing-v1:
  description: 5 ORCA people crossing an open 20 m square through its centre (CrowdNav), 128 episodes
  overrides: [env/crowd=circle_crossing, reward.terminate_on_pedestrian_collision=true]
  episodes: 128
flow-v1:
  description: 8 ORCA people walking between random points of random maps, 128 episodes
  overrides: [env/crowd=flow, reward.terminate_on_pedestrian_collision=true]
  episodes: 128
junction-v1:
  description: 4 ORCA people crossing the pair's junction, 128 episodes
  overrides: [env/crowd=junction, reward.terminate_on_pedestrian_collision=true]
  episodes: 128
doorway-v1:
  description: 3 ORCA people stepping out of doors across the pair's corridor, 128 episodes
  overrides: [env/crowd=doorway, reward.terminate_on_pedestrian_collision=true]
  episodes: 128
