# A shield over the agent's actions (gdrl.shield.Shield) that knows the pair's own state (speed,
# turn rate, hitch angle: the wheels' and the cane sensor's readings): it masks the actions from
# which no continuation keeps the hitch angle within robot.max_hitch_angle (no jackknife).
name: pair
build:
  _target_: gdrl.shield.Shield.for_policy
  _partial_: true          # called with the policy and the env
  knows: pair
  horizon: 6               # [steps] 3 s at dt = 0.5 s, the first action's step included
  primitives: 1            # after the first action, one action held
punish: null             # [reward] (training) the agent's own action where the shield ruled it out and
                         # another was safe, also stored as a transition ending with this reward, e.g. -1
