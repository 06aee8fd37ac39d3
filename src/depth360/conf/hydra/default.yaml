run:
  dir: outputs/${task_name}/${now:%Y-%m-%d_%H-%M-%S}
sweep:
  dir: multirun/${task_name}/${now:%Y-%m-%d_%H-%M-%S}
  # Short, unique job folders (the full override list can exceed the file-name length limit).
  subdir: ${hydra.job.num}_${task_name}_seed${seed}
job:
  chdir: false
  config:
    override_dirname:
      exclude_keys: [ckpt_path, seed]
