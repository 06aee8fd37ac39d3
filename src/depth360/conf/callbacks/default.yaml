# Checkpoints (README, "Checkpoints"): `last.ckpt` is always the latest state - every
# `last_checkpoint.every_n_train_steps` steps, at the end, on an exception and on SIGINT / SIGTERM
# (exact resume with `ckpt_path=`) - and the best on the simulator validation Abs-Rel is kept
# separately (`step<NNNNNN>.ckpt`). Every write is atomic (temporary file, then rename).
model_checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: "step{step:06d}"
  auto_insert_metric_name: false
  monitor: val/sim/abs_rel
  mode: min
  save_last: false
  save_top_k: 1
last_checkpoint:
  _target_: depth360.checkpointing.LatestCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  every_n_train_steps: 50
  # Ctrl-C finishes the running step, saves last.ckpt and exits 130 (Ctrl-C twice: at once).
  handle_sigint: true
lr_monitor:
  _target_: lightning.pytorch.callbacks.LearningRateMonitor
  logging_interval: step
# The W&B image panels of the training step (depth360.dashboard): every `every_n_steps` steps;
# null takes model.log_images_every_n_steps (0 = never).
dashboard:
  _target_: depth360.dashboard.DashboardPanels
  every_n_steps: null
# Off here; `callbacks=ema` (callbacks/ema.yaml) evaluates a moving average of the weights.
weight_averaging: null
# Stops before an optimizer step whose gradients hold NaN/inf, naming the parameters; the weights and
# the last.ckpt saved on that error stay those of the last finished step (depth360.guards).
finite_gradients:
  _target_: depth360.guards.FiniteGradients
  max_names: 8
