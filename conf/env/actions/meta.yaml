# highway-env's DiscreteMetaAction: 0 LEFT, 1 IDLE, 2 RIGHT, 3 FASTER, 4 SLOWER; speed levels
# 0.12, 0.24, 0.36 m/s; LEFT/RIGHT command a turn rate of +-0.6 rad/s, the differential drive's
# control (gdrl.envs.actions.ActionConfig).
kind: meta
