# W&B (offline unless you set logger.wandb.offline=false after `wandb login`) and a CSV log beside it.
wandb:
  _target_: lightning.pytorch.loggers.WandbLogger
  project: depth360
  name: ${task_name}
  save_dir: ${paths.output_dir}
  offline: true
  log_model: false
csv:
  _target_: lightning.pytorch.loggers.CSVLogger
  save_dir: ${paths.output_dir}
  name: csv
