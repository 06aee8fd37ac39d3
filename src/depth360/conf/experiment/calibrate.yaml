# @package _global_
# What `python -m depth360.calibrate` trains: rung d of the ladder (depth, pose and a global
# axisymmetric lens from J_bimg + J_sm + J_pose, docs/lens.md) on a GS-style dataset of the user's
# own video, with no ground truth anywhere: no validation or test sets, the last weights kept. The
# calibration tool sets the data root and sizes the schedule (steps and warm-ups) from the video.
#   python train.py +experiment=calibrate data.real_root=<GS-style dataset>
defaults:
  - selfsup_learned_camera
  - override /data: gs
  - _self_
task_name: calibrate
data:
  real_root: ???
  sim_root: null
  builtin: null
  train_sources: [real]
trainer:
  # Nothing to validate on: no GT depth in a user's video.
  limit_val_batches: 0
  num_sanity_val_steps: 0
callbacks:
  model_checkpoint: null
test: false
optimized_metric: null
report:
  table: null
  row: null
  order: null
