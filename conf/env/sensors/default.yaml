# @package env
# LiDAR (Table 1: 10 m range) and the cane's angle sensors.
lidar:
  beams: 64            # [count] 360 degrees, beam 0 ahead, counter-clockwise
  max_range: 10.0      # [m]
  noise_std: 0.01      # [m]
  max_iterations: 40   # [count] ray-march iterations (exact on the default maps)
  compile: true        # torch.compile the ray march: ~10 s once, 1.3x faster steps at B = 64
  observation_range: 4.0   # [m] vector obs: ranges (and target distance) clipped to this, / it
cane_sensor:
  noise_std: 0.01      # [rad] hitch-angle noise
