# The paper's robot+follower reward among people: each body's contact with a person costs as much
# as a wall and ends the episode; a person within CrowdNav's discomfort distance (0.2 m) costs a
# little every step, twice as much at the guided person as at the robot.
defaults:
  - paper
  - _self_
name: crowd
weights:
  robot_pedestrian_collision: -1.0
  follower_pedestrian_collision: -1.0
  robot_pedestrian_proximity: -0.05
  follower_pedestrian_proximity: -0.1
terminate_on_pedestrian_collision: true
