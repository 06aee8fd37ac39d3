# Checkpoints: `last.ckpt` (exact resume) and the best on the simulator validation Abs-Rel.
model_checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: "step{step:06d}"
  auto_insert_metric_name: false
  monitor: val/sim/abs_rel
  mode: min
  save_last: true
  save_top_k: 1
lr_monitor:
  _target_: lightning.pytorch.callbacks.LearningRateMonitor
  logging_interval: step
