# highway-env's DiscreteMetaAction: 0 LEFT, 1 IDLE, 2 RIGHT, 3 FASTER, 4 SLOWER; speed levels
# 0.12, 0.24, 0.36 m/s, turns on a 2 m arc (gdrl.envs.actions.ActionConfig).
kind: meta
