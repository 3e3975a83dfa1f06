# TorchRL's Weights & Biases logger (needs `pip install wandb` and a login; offline works too).
_target_: torchrl.record.loggers.WandbLogger
exp_name: train
project: gdrl
offline: false
