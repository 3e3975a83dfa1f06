# @package env
# Noise-free sensors: the default sensors without their noise.
defaults:
  - default
  - _self_

lidar:
  noise_std: 0.0       # [m]
cane_sensor:
  noise_std: 0.0       # [rad]
