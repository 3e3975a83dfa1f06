# A shield over the agent's actions (gdrl.shield.Shield) that knows the map as well, as the
# lookahead and lattice baselines do: it masks the actions from which no continuation keeps the
# robot, the cane and the follower off obstacles and the hitch angle within its limit.
name: map
build:
  _target_: gdrl.shield.Shield.for_policy
  _partial_: true          # called with the policy and the env
  knows: map
  horizon: 12              # [steps] 6 s at dt = 0.5 s, the first action's step included
  primitives: 2            # after the first action: one held, then another (turn, then straighten)
punish: null             # [reward] (training) the agent's own action where the shield ruled it out and
                         # another was safe, also stored as a transition ending with this reward, e.g. -1
