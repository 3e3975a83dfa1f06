# 9 actions: speed-level change (-1, 0, +1) x turn (left, straight, right).
kind: lattice
