# A shield over the agent's actions (gdrl.shield.Shield) that knows the map and the people the
# robot sees: map's rule, and over the first people_horizon steps no body of the pair within
# margin of a person walking on at their velocity, closer than the pair standing still would be
# (the people avoid the pair; it answers for its own motion). Needs people
# (env.pedestrians.count > 0) and, to yield, a standstill (env/actions=stop).
name: crowd
build:
  _target_: gdrl.shield.Shield.for_policy
  _partial_: true          # called with the policy and the env
  knows: crowd
  horizon: 12              # [steps] 6 s at dt = 0.5 s, the first action's step included
  primitives: 2            # after the first action: one held, then another (turn, then straighten)
  margin: 0.3              # [m] as policy=velocity_obstacle's: CrowdNav's 0.2 m discomfort distance and a step's error
  fallback: policy         # no action safe, no plan left: policy (its own) | longest (its best of those kept safe longest)
  people_horizon: 6        # [steps] 3 s: velocity_obstacle's horizon (people turn; a constant velocity holds a few s)
punish: null             # [reward] (training) the agent's own action where the shield ruled it out and
                         # another was safe, also stored as a transition ending with this reward, e.g. -1
