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
punish: null             # [reward] (training) each action the shield rules out, stored as a transition
                         # ending with this reward (Alshiekh et al. 2018), e.g. -1; null: off
