# 9 actions: speed-level change (-1, 0, +1) x turn (left, straight, right).
kind: lattice
target_speeds: [0.12, 0.24, 0.36]  # [m/s]
turn_radius: 2.0                   # [m]
initial_speed_level: 0
