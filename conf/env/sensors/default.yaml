# @package env
# LiDAR (Table 1: 10 m range, 64 beams, 1 cm noise, compiled ray march) and the cane's angle
# sensors (0.01 rad noise): the defaults of gdrl.envs.config.LidarConfig and CaneSensorConfig.
