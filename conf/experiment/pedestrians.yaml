# @package _global_
# The agent among walking people: 8 pedestrians per world (Helbing & Molnár's social force,
# gdrl.sim.crowd), seen by the LiDAR as discs; touching one costs as much as a wall, and coming
# within CrowdNav's discomfort distance (0.2 m) costs a little every step.
#   python -m gdrl.train experiment=pedestrians
#   python -m gdrl.evaluate checkpoint=PATH env.pedestrians.count=8
# The ablation among people:
#   python -m gdrl.train -m experiment=pedestrians reward=robot_only,paper "hydra.sweeper.params.seed='range(3)'"
env:
  pedestrians:
    count: 8
reward:
  weights:
    pedestrian_collision: -1.0
    pedestrian_proximity: -0.05
  terminate_on_pedestrian_collision: true
