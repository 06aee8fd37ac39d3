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
loss:
  pose: true
callbacks:
  model_checkpoint:
    monitor: val/sim/abs_rel
optimized_metric: test/real/abs_rel
report:
  row: "b: depth + pose (J_bimg + J_sm + J_pose), true lens"
  median_scaled: false
  order: 1
