# The paper's baseline: the robot avoids only its own collisions. The follower's collisions and
# jackknifes are still recorded (reward_terms.*, collision.follower, collision.jackknife) but
# cost nothing and end nothing.
defaults:
  - paper
  - _self_
name: robot_only
weights:
  follower_collision: 0.0
  follower_in_margin: 0.0
  jackknife: 0.0
terminate_on_follower_collision: false
terminate_on_jackknife: false
