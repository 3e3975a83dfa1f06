# A dueling network that reads the crowd (gdrl.models.CrowdAttentionDQN): SARL's attention
# pooling over the observed people (Chen et al. 2019) beside an MLP trunk over the LiDAR and the
# robot's state, then the dueling head (eq. 7).
#   python -m gdrl.train model=crowd_attention env.observation=vector_pedestrians env.pedestrians.count=8
name: crowd_attention
observation: vector_pedestrians   # the env.observation this network reads
network:
  _target_: gdrl.models.CrowdAttentionDQN
  beams: ${env.lidar.beams}
  people: ${env.observed_pedestrians}
  history: ${env.observation_history}
  num_cells: [256, 256]      # trunk hidden layers (the LiDAR and the robot's state)
  feature_size: 256          # trunk output
  embed: [64, 64]            # each person's embedding with the robot's state
  crowd_features: 64         # the pooled crowd feature
  head_hidden: 256           # hidden units of the value and advantage streams
