# @package _global_
# Self-supervision ladder, rung c (docs/ladder.md): rung b on the `real` domain's sequences (sensor
# noise, vignetting, exposure drift, JPEG, a strongly reflective floor) with the floor losses
# J_fcl + J_lbl, which exist for the reflective floor. Evaluated on the real domain's test scenes.
#   python train.py +experiment=selfsup_real_domain
defaults:
  - selfsup_learned_pose
  - _self_
task_name: selfsup_real_domain
data:
  builtin_sequences: real
loss:
  fcl: true
  lbl: true
# The schedule these rungs were measured with (docs/ladder.md): rung b's before its pose warm-up.
model:
  optim:
    pose_warmup_steps: 0
trainer:
  max_steps: 1000
report:
  row: "c: rung b on the real domain + J_fcl + J_lbl"
  order: 2
