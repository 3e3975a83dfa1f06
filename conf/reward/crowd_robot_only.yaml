# The paper's robot-only baseline among people: the robot avoids its own contacts, with walls
# and with people. The follower's contacts (walls, people) and jackknifes are recorded but cost
# nothing and end nothing.
defaults:
  - crowd
  - _self_
name: crowd_robot_only
weights:
  follower_collision: 0.0
  follower_in_margin: 0.0
  jackknife: 0.0
  follower_pedestrian_collision: 0.0
  follower_pedestrian_proximity: 0.0
terminate_on_follower_collision: false
terminate_on_jackknife: false
terminate_on_follower_pedestrian_collision: false
