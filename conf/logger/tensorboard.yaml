# TorchRL's TensorBoard logger, into the run directory (needs `pip install tensorboard`).
_target_: torchrl.record.loggers.TensorboardLogger
exp_name: train
