# The robot-cane-follower world (gdrl.GuideDogEnv). Every key, its default and its unit is
# written once, in the dataclass gdrl.envs.config.GuideDogConfig (the schema below); this file
# and its groups state only what differs. `python -m gdrl.train --cfg job` prints them all.
defaults:
  - guide_dog_schema   # gdrl.envs.config.GuideDogConfig
  - robot: igdr
  - sensors: default
  - actions: meta
  - _self_
  - crowd: null        # env/crowd=NAME: a crowd scenario suite (conf/env/crowd/), over the above

seed: ${seed}          # the run's seed drives the env's generator (episode draws, sensor noise)
