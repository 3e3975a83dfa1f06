# highway-env's DiscreteMetaAction with a standstill level: SLOWER from 0.12 m/s stops the pair
# (0, 0.12, 0.24, 0.36 m/s), to let a person pass. At rest LEFT and RIGHT hold still
# (turn_at_rest: false): a spin on the spot would swing the cane round into a jackknife.
kind: meta
target_speeds: [0.0, 0.12, 0.24, 0.36]
initial_speed_level: 1  # [level] start at 0.12 m/s, as meta does
turn_at_rest: false
