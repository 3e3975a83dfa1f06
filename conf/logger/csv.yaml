# TorchRL's CSV logger, into the run directory (scalars/*.csv).
_target_: torchrl.record.loggers.CSVLogger
exp_name: train
