# The paper's D3QN (Table 2): 4 x (3x3 conv, ReLU, 2x2 max-pool) with 16, 32, 32, 64 filters,
# then value and advantage streams combined as eq. 7.
name: d3qn
observation: frames
network:
  _target_: gdrl.models.D3QN
  frame_stack: ${env.frame_stack}
  num_cells: [16, 32, 32, 64]
  kernel_size: 3
  pool: 2
  value_hidden: 256          # the text says 256; Table 2 lists 512
  advantage_hidden: 256
  trunk_dtype: float32       # bfloat16: the conv trunk under autocast (CPU AMX / GPU); head fp32;
                             # auto: bfloat16 where the device has bf16 kernels, else float32
  channels_last: true        # NHWC weights and input for the trunk (faster oneDNN convolutions)
