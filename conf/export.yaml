# python -m gdrl.export checkpoint=PATH [format=onnx|pt2] [output=FILE]: the greedy policy of a
# trained agent as an ONNX (for gdrl.deploy and onnxruntime) or torch.export (.pt2) graph, with
# a JSON sidecar FILE.json (observation layout, beams, action set, gdrl version).
defaults:
  - override hydra/job_logging: stdout   # a log on the console, no log file
  - _self_

checkpoint: null     # PATH of a checkpoint.pt written by gdrl.train
format: onnx         # onnx | pt2
trust_checkpoint: false  # true: also rebuild an older checkpoint's OmegaConf and numpy containers
output: null         # FILE; default: policy.<format> next to the checkpoint

hydra:
  output_subdir: null  # an export writes its file and sidecar only: no run directory
  run:
    dir: .
  job:
    chdir: false
