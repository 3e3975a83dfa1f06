# The run and sweep directories of every gdrl app (train, evaluate, demo): each names its
# task_name, so a run lands in outputs/<task>/<date_time> and a multirun's jobs in
# outputs/multirun/<task>/<date_time>/<job number>.
run:
  dir: outputs/${task_name}/${now:%Y-%m-%d_%H-%M-%S}
sweep:
  dir: outputs/multirun/${task_name}/${now:%Y-%m-%d_%H-%M-%S}
  subdir: ${hydra.job.num}
job:
  chdir: false           # paths on the command line stay relative to where you are
