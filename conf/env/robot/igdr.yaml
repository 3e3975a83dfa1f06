# The paper's Intelligent Guide Dog Robot (Table 1) and its follower.
length: 0.70          # [m] footprint along the heading
width: 0.50           # [m] footprint across
max_speed: 0.36       # [m/s]
max_accel: 0.5        # [m/s^2]
cane_length: 1.5      # [m] hitch to follower
hitch_offset: null    # [m] behind the robot centre; null = rear edge (length / 2); 0 = paper eq. 1
follower_radius: 0.25 # [m] the person as a disc
