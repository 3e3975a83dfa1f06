# Dueling MLP for vector observations (TorchRL's DuelingMlpDQNet, ReLU).
name: dueling_mlp
observation: vector          # the env.observation this network reads
network:
  _target_: gdrl.models.dueling_mlp
  num_cells: [256, 256]      # trunk hidden layers
  feature_size: 256          # trunk output
  head_hidden: 256           # hidden units of the value and advantage streams
