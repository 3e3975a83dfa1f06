# @package env
# Noise-free sensors.
lidar:
  beams: 64
  max_range: 10.0      # [m]
  noise_std: 0.0       # [m]
  max_iterations: 40
  compile: true        # torch.compile the ray march: ~10 s once, 1.3x faster steps at B = 64
  observation_range: 4.0   # [m] vector obs: ranges (and target distance) clipped to this, / it
cane_sensor:
  noise_std: 0.0       # [rad]
