# The paper's baseline: the robot avoids only its own collisions. Follower collisions are still
# recorded (reward_terms.follower_collision, collision.follower) but cost nothing and end nothing.
defaults:
  - paper
  - _self_
name: robot_only
weights:
  follower_collision: 0.0
  follower_in_margin: 0.0
terminate_on_follower_collision: false
