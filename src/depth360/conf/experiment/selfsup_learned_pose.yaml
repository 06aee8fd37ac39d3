# @package _global_
# Self-supervision ladder, rung b (docs/ladder.md): depth and pose, J_bimg + J_sm + J_pose (the
# pose net learns the motion; J_pose ties it to the integrated velocities, which makes the depth
# metric), the true lens, the clean `sim` domain's sequences. Reported without median scaling.
#   python train.py +experiment=selfsup_learned_pose
defaults:
  - selfsup_oracle_pose
  - _self_
task_name: selfsup_learned_pose
model:
  pose_source: net
  # The pose net reads the 360 view at half resolution (64 x 256): ego-motion needs less detail
  # than depth, and at full resolution its two calls per sample would double the step.
  pose_input_scale: 0.5
  # From random init f_pose needs ~1000 steps before it reads the motion (J_pose stays at the
  # zero-motion level for ~600 steps); until then its poses mislead J_bimg. It first trains alone on
  # J_pose (no depth computed: 4x cheaper steps), then 1000 steps of the joint objective as rung a.
  # Without the warm-up: held-out raw Abs-Rel 0.387 after 1000 steps (docs/ladder.md).
  optim:
    pose_warmup_steps: 1500
loss:
  pose: true
trainer:
  max_steps: 2500
  val_check_interval: 500
callbacks:
  model_checkpoint:
    monitor: val/sim/abs_rel
optimized_metric: test/real/abs_rel
report:
  row: "b: depth + pose (J_bimg + J_sm + J_pose), true lens"
  median_scaled: false
  order: 1
