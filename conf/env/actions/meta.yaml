# highway-env's DiscreteMetaAction: 0 LEFT, 1 IDLE, 2 RIGHT, 3 FASTER, 4 SLOWER.
kind: meta
target_speeds: [0.12, 0.24, 0.36]  # [m/s] FASTER / SLOWER move between these
turn_radius: 2.0                   # [m] LEFT / RIGHT drive an arc of this radius
initial_speed_level: 0             # index into target_speeds at reset
