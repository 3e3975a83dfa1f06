# The paper's Intelligent Guide Dog Robot (Table 1) and its follower: the defaults of
# gdrl.sim.robot.RobotConfig (0.70 x 0.50 m, 0.36 m/s, 1.5 m cane hitched at the rear edge).
# A variant states what differs, e.g. `cane_length: 1.2  # [m]`.
